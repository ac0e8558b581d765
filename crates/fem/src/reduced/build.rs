//! Building a reduced model, stage by stage: the basis ([`super::basis`]), the projection
//! of the loads and volumes ([`super::projection`]), the training states and the element
//! weights ([`super::training`]).

use super::basis::Basis;
use super::model::OfflineStages;
use super::model::ReducedModel;
use super::model::ReducedReport;
use super::model::ReducedSettings;
use super::projection::projected_loads;
use super::projection::volume_cubic;
use super::training::Columns;
use super::training::hyper_reduce;
use super::training::training_pressures;
use crate::assembly::Formulation;
use crate::assembly::Supports;
use crate::error::FemError;
use crate::finite_strain::domain::Domain;
use crate::finite_strain::hyperelastic::HyperelasticMaterial;
use crate::finite_strain::newton::Discrete;
use crate::finite_strain::newton::LargeStrainTissue;
use crate::finite_strain::newton::LoadError;
use rayon::prelude::*;
use std::sync::Arc;

/// Build the reduced model of the tissue on `mesh`.
pub fn build<M: Domain + Send + 'static>(
    mesh: Arc<M>,
    materials: Vec<Arc<dyn HyperelasticMaterial>>,
    supports: Supports,
    formulation: Formulation,
    settings: &ReducedSettings,
) -> Result<ReducedModel, LoadError> {
    let started = std::time::Instant::now();
    if !(settings.range_pa > 0.0 && settings.range_pa.is_finite()) {
        return Err(FemError::Solver(format!(
            "the reduced model's range must be a positive pressure, not {} Pa",
            settings.range_pa
        ))
        .into());
    }
    let tissue = LargeStrainTissue {
        mesh: mesh.as_ref(),
        materials: materials.clone(),
        supports,
        formulation,
    };
    if tissue.materials.len() < mesh.regions().max(1) {
        return Err(FemError::Material("a region has no material".into()).into());
    }
    let problem = Discrete::new(&tissue)?;
    let n = mesh.footprints();
    let mut stages = OfflineStages::default();
    let mut clock = std::time::Instant::now();
    let mut lap = || {
        let s = clock.elapsed().as_secs_f64();
        clock = std::time::Instant::now();
        s
    };
    let basis = Basis::new(&problem, settings.precision)?;
    stages.basis_s = lap();
    let phi = &basis.phi;
    let m = basis.m;
    let (load_c, load_d, load_e) = projected_loads(&problem, phi, m, basis.u_modes);
    let (vol_a, vol_b, vol_t) = volume_cubic(&problem, phi, m, basis.u_modes);
    stages.projection_s = lap();
    let pressures = training_pressures(n, settings.training_states, settings.range_pa);
    // Stage 1: the basis' own second-order states at a third of the training pressures,
    // where they lie near equilibrium and invert no element.
    let taylor: Vec<Vec<f64>> = pressures
        .iter()
        .map(|z| {
            let third: Vec<f64> = z.iter().map(|p| p / 3.0).collect();
            basis.coordinates(&basis.taylor_state(&third))
        })
        .collect();
    let mut columns = Columns::new(&problem, phi, &taylor)?;
    let first = hyper_reduce(&problem, phi, &columns, settings.ecsw_tolerance, &[]);
    stages.first_fit_s = lap();
    let domain: Arc<dyn Domain + Send> = mesh.clone();
    let mut model = ReducedModel {
        domain,
        materials,
        m,
        n,
        nodal_len: problem.nodal_len(),
        linear: first.linear,
        tangent_at_rest: columns.linear.clone(),
        samples: first.samples,
        load_c,
        load_d,
        load_e,
        vol_a,
        vol_b,
        vol_t,
        basis: Vec::new(),
        dof_map: problem.dofs.map.clone(),
        free: problem.dofs.free,
        supports,
        formulation,
        report: ReducedReport {
            basis_size: m,
            linear_modes: n,
            derivative_modes: basis.u_modes - n,
            pressure_modes: m - basis.u_modes,
            elements: mesh.element_count(),
            sampled_elements: 0,
            training_states: 0,
            ecsw_residual: first.residual,
            range_pa: settings.range_pa,
            full_unknowns: problem.unknowns(),
            offline_s: 0.0,
            offline_stages: OfflineStages::default(),
        },
    };
    // Stage 2: that first model's own equilibria at the training pressures (through two
    // thirds of each), and the final fit over both sets of states.
    let own: Vec<Vec<f64>> = pressures
        .par_iter()
        .filter_map(|z| {
            let two_thirds: Vec<f64> = z.iter().map(|p| 2.0 * p / 3.0).collect();
            let on_the_way = model.equilibrium(&two_thirds, None).ok()?;
            model.equilibrium(z, Some(&on_the_way.q)).ok().map(|s| s.q)
        })
        .collect();
    stages.training_s = lap();
    // From the first fit's elements: most of them stay, so most of the active-set changes
    // (a least-squares solve each) are not repeated.
    let start: Vec<usize> = model.samples.iter().map(|s| s.element).collect();
    columns.extend(&problem, phi, &own, false);
    let last = hyper_reduce(&problem, phi, &columns, settings.ecsw_tolerance, &start);
    stages.final_fit_s = lap();
    model.linear = last.linear;
    model.samples = last.samples;
    model.report.sampled_elements = model.samples.len();
    model.report.training_states = columns.states.len();
    model.report.ecsw_residual = last.residual;
    model.report.offline_s = started.elapsed().as_secs_f64();
    model.report.offline_stages = stages;
    model.basis = basis.phi;
    Ok(model)
}
