//! Small-strain linear elasticity of the limb (docs/model.md section 5): the 10-node tetrahedron
//! in the displacement and the mixed (Taylor-Hood) form, the axisymmetric 6-node triangle in
//! both, each an [`crate::assembly::ElementSystem`]; the 3D compliance entry point; strains,
//! stresses and sampling of the resulting fields.

pub mod axisym;
pub mod compliance;
pub mod element;
pub mod mixed;
pub mod sample;
pub mod solid;
pub mod strain;
