//! The unknowns of a tissue problem: how the limb is held ([`Supports`]) and which nodal
//! components are free ([`Dofs`]).

use crate::error::FemError;
use serde::{Deserialize, Serialize};

/// How an end face of the limb is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EndCondition {
    /// Nothing holds it.
    Free,
    /// u_z = 0: the end slides in its plane (with a bone and both ends sliding: plane strain).
    #[default]
    Sliding,
    /// u = 0.
    Clamped,
}

/// Supports of the tissue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Supports {
    /// The bone surface is fixed (only meaningful when the mesh has a bone).
    pub bone_fixed: bool,
    /// The end at z = 0.
    pub bottom: EndCondition,
    /// The end at z = L.
    pub top: EndCondition,
}

/// The numbering of the unknowns: `map[3 n + i]` is the free index of node n's component i,
/// or `None` where a support holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Dofs {
    /// Free index per nodal component.
    pub map: Vec<Option<usize>>,
    /// Number of free unknowns.
    pub free: usize,
}

impl Supports {
    /// The bone fixed, both ends sliding: plane strain on a cylinder.
    pub fn plane_strain() -> Supports {
        Supports {
            bone_fixed: true,
            bottom: EndCondition::Sliding,
            top: EndCondition::Sliding,
        }
    }

    /// Whether the fixed bone holds the limb (given whether the mesh has one), or the error
    /// naming the missing constraint when nothing stops a rigid-body motion.
    pub fn check(&self, mesh_has_bone: bool) -> Result<bool, FemError> {
        let bone_holds = mesh_has_bone && self.bone_fixed;
        if !bone_holds && self.bottom != EndCondition::Clamped && self.top != EndCondition::Clamped
        {
            return Err(FemError::Unconstrained(
                "without a fixed bone, free or sliding ends leave rigid-body motions of the limb unconstrained: \
                 add a bone, or clamp an end"
                    .into(),
            ));
        }
        Ok(bone_holds)
    }
}

impl Dofs {
    /// Number the unknowns not marked fixed, in order.
    pub fn from_fixed(fixed: &[bool]) -> Dofs {
        let mut free = 0;
        let map = fixed
            .iter()
            .map(|&x| {
                if x {
                    None
                } else {
                    free += 1;
                    Some(free - 1)
                }
            })
            .collect();
        Dofs { map, free }
    }
}
