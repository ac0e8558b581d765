//! The model tabulated as a response surface of the loads ([`super::response_surface`]) and
//! the surface's error against the model.

use super::model::ReducedError;
use super::model::ReducedModel;
use super::model::ReducedState;
use super::model::SAMPLE_TOLERANCE;
use super::model::SEED_EVERY;
use rayon::prelude::*;

/// How well a response surface stands for the reduced model it was fitted to.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SurfaceReport {
    /// Its total degree in the loads.
    pub degree: usize,
    /// Its monomials.
    pub terms: usize,
    /// Reduced equilibria it was fitted to.
    pub fit_points: usize,
    /// Further equilibria it was checked against.
    pub check_points: usize,
    /// The largest volume error at the check points, over the largest volume there.
    pub volume_error: f64,
    /// The largest Jacobian error there, over the Jacobian's largest entry.
    pub jacobian_error: f64,
    /// Wall-clock time of the fit and the check, s.
    pub build_s: f64,
}

impl ReducedModel {
    /// The reduced equilibria at `points` to [`SAMPLE_TOLERANCE`]. Without `known` solutions,
    /// every [`SEED_EVERY`]th point is solved from rest first; each other point starts from the
    /// nearest solved one (of `known`, else of those seeds), moved along its dq/dz to the
    /// point's loads, and from rest again if Newton fails from there.
    pub(super) fn samples(
        &self,
        points: Vec<Vec<f64>>,
        known: &[(Vec<f64>, ReducedState)],
    ) -> Result<Vec<(Vec<f64>, ReducedState)>, ReducedError> {
        let at_loads = |z: &[f64], e: ReducedError| match e {
            ReducedError::NotConverged(why) => {
                let kpa: Vec<String> = z.iter().map(|p| format!("{:.2}", p * 1e-3)).collect();
                ReducedError::NotConverged(format!("{why}, at loads [{}] kPa", kpa.join(", ")))
            }
            other => other,
        };
        let cold = |z: &[f64]| {
            (self.equilibrium_within(z, None, SAMPLE_TOLERANCE)).map_err(|e| at_loads(z, e))
        };
        let seeds: Vec<(Vec<f64>, ReducedState)> = if known.is_empty() {
            (points
                .iter()
                .step_by(SEED_EVERY)
                .collect::<Vec<_>>()
                .into_par_iter())
            .map(|z| Ok((z.clone(), cold(z)?)))
            .collect::<Result<_, ReducedError>>()?
        } else {
            Vec::new()
        };
        let from: &[(Vec<f64>, ReducedState)] = if known.is_empty() { &seeds } else { known };
        let (m, n) = (self.m, self.n);
        let solved: Vec<Option<ReducedState>> = (points.par_iter().enumerate())
            .map(|(i, z)| {
                if known.is_empty() && i % SEED_EVERY == 0 {
                    return Ok(None);
                }
                let distance = |(z0, _): &&(Vec<f64>, ReducedState)| -> f64 {
                    z.iter().zip(z0).map(|(a, b)| (a - b) * (a - b)).sum()
                };
                let nearest = from
                    .iter()
                    .min_by(|a, b| distance(a).total_cmp(&distance(b)));
                let Some((z0, s0)) = nearest else {
                    return cold(z).map(Some);
                };
                let q: Vec<f64> = (0..m)
                    .map(|r| {
                        let row = &s0.dq_dz[r * n..(r + 1) * n];
                        s0.q[r]
                            + (row.iter().zip(z.iter().zip(z0)))
                                .map(|(d, (a, b))| d * (a - b))
                                .sum::<f64>()
                    })
                    .collect();
                match self.newton(z, Some(&q), SAMPLE_TOLERANCE) {
                    Ok(state) => Ok(Some(state)),
                    Err(_) => cold(z).map(Some),
                }
            })
            .collect::<Result<_, ReducedError>>()?;
        let mut seeded = seeds.into_iter().map(|(_, s)| s);
        Ok((points.into_iter().zip(solved))
            .map(|(z, s)| {
                let s = s.or_else(|| seeded.next());
                (
                    z,
                    s.unwrap_or_else(|| unreachable!("a seed for every point left")),
                )
            })
            .collect())
    }

    /// Fit a response surface of total degree `degree` over the model's range to its
    /// equilibria (twice as many equations as coefficients), and check it at a further 20.
    pub fn tabulate(
        &self,
        degree: usize,
    ) -> Result<
        (
            crate::reduced::response_surface::ResponseSurface,
            SurfaceReport,
        ),
        ReducedError,
    > {
        self.tabulate_with_state(degree)
            .map(|(volumes, _, report)| (volumes, report))
    }

    /// [`ReducedModel::tabulate`], with the surface of the reduced coordinates q(z) fitted to
    /// the same equilibria (their values and dq/dz): a state at any load in microseconds,
    /// whose stress [`ReducedModel::stress_at`] reads at a point.
    pub fn tabulate_with_state(
        &self,
        degree: usize,
    ) -> Result<
        (
            crate::reduced::response_surface::ResponseSurface,
            crate::reduced::response_surface::ResponseSurface,
            SurfaceReport,
        ),
        ReducedError,
    > {
        use crate::reduced::response_surface::ResponseSurface;
        let started = std::time::Instant::now();
        let (n, range) = (self.n, self.report.range_pa);
        let terms = ResponseSurface::terms(n, degree);
        let interior = (2 * terms).div_ceil(n + 1) + 10;
        let states = self.samples(ResponseSurface::points(n, range, interior, 0), &[])?;
        let volumes = |(z, s): &(Vec<f64>, ReducedState)| {
            (z.clone(), s.volumes_m3.clone(), s.jacobian_m3_pa.clone())
        };
        let fit: Vec<_> = states.iter().map(volumes).collect();
        let at_rest = self.equilibrium(&vec![0.0; n], None)?;
        let surface = ResponseSurface::fit(n, range, degree, &at_rest.jacobian_m3_pa, &fit);
        let checks: Vec<_> = (self
            .samples(ResponseSurface::points(n, range, 20, 10_000), &states)?)
        .iter()
        .map(volumes)
        .collect();
        let of_q: Vec<_> = (states.into_iter())
            .map(|(z, s)| (z, s.q, s.dq_dz))
            .collect();
        let state = ResponseSurface::fit_outputs(n, self.m, range, degree, at_rest.dq_dz, &of_q);
        let (mut dv, mut dj, mut vmax, mut jmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut v, mut j) = (vec![0.0; n], vec![0.0; n * n]);
        for (z, vr, jr) in &checks {
            surface.evaluate(z, &mut v, Some(&mut j));
            for k in 0..n {
                dv = dv.max((v[k] - vr[k]).abs());
                vmax = vmax.max(vr[k].abs());
            }
            for i in 0..n * n {
                dj = dj.max((j[i] - jr[i]).abs());
                jmax = jmax.max(jr[i].abs());
            }
        }
        let report = SurfaceReport {
            degree,
            terms,
            fit_points: fit.len(),
            check_points: checks.len(),
            volume_error: dv / vmax.max(f64::MIN_POSITIVE),
            jacobian_error: dj / jmax.max(f64::MIN_POSITIVE),
            build_s: started.elapsed().as_secs_f64(),
        };
        Ok((surface, state, report))
    }
}
