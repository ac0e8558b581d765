//! Veins joined into a network (docs/model.md section 9): lines ([`VeinFlow`]) whose ends meet
//! at nodes, each node a junction or a sinus, stepped together by backward Euler.
//!
//! At a node the blood's mass is conserved and the static pressure is continuous: every end
//! joined there sees the node's pressure p_J across its joining resistance (zero by default),
//! `p_J - p_cell = R Q` at a distal end and `p_cell - p_J = R Q` at a proximal one. Static
//! rather than total pressure (openBF's arterial junctions take the total): at venous speeds
//! (below about 0.3 m/s) the dynamic pressure rho u^2 / 2 is under 50 Pa against transmural
//! pressures of kPa under a sleeve, and static continuity keeps a node's equations linear in its
//! pressure. A junction holds no blood: the flows joined there sum to zero. A sinus (a calf
//! muscle's venous sinus) is a compliant compartment whose volume V sets its transmural pressure
//! through [`SinusLaw`], the external pressure the tissue's at its centre; its volume changes by
//! the flows joined there.
//!
//! One Newton iteration of a step: each line linearises its equations at its nodes' present
//! pressures and solves for its update and for the update's sensitivity to each of its end
//! nodes' pressures (its own tridiagonal system, [`VeinFlow::solve_update`], factored once, one
//! more right-hand side per joined end); the nodes' mass balances, with the end flows written
//! through those sensitivities, are a small dense system in the nodes' unknowns (a pressure per
//! junction, a volume per sinus); its solution gives every line its update. Valves turn as in a
//! single line: fixed through a solve, turned where the solution contradicts them, and solved
//! again.

use crate::error::VeinError;
use crate::flow::{State, VeinFlow};
use crate::stepping;
use serde::{Deserialize, Serialize};

/// The pressure-volume law of a sinus: `p - p_ext = K [(V/V0)^n1 - (V/V0)^(-n2)]`, Shapiro's
/// tube law with the volume in place of the area (a compartment that distends stiffly and
/// collapses softly, V > 0 under any finite pressure).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SinusLaw {
    /// The volume at zero transmural pressure, m^3.
    pub volume0_m3: f64,
    /// K, Pa.
    pub stiffness_pa: f64,
    /// The distension exponent n1.
    pub n1: f64,
    /// The collapse exponent n2.
    pub n2: f64,
}

impl SinusLaw {
    /// The transmural pressure at volume `v_m3` and its slope, Pa and Pa/m^3.
    pub fn transmural_and_slope(&self, v_m3: f64) -> (f64, f64) {
        let x = v_m3 / self.volume0_m3;
        let (a, b) = (x.powf(self.n1), x.powf(-self.n2));
        let p = self.stiffness_pa * (a - b);
        let dp = self.stiffness_pa * (self.n1 * a + self.n2 * b) / v_m3;
        (p, dp)
    }

    /// The volume at transmural pressure `p_pa`, m^3 (the law is increasing in V: bisection
    /// on log V over twelve decades of V0, to rounding).
    pub fn volume_at_pa(&self, p_pa: f64) -> f64 {
        let (mut lo, mut hi) = (
            -6.0 * std::f64::consts::LN_10,
            6.0 * std::f64::consts::LN_10,
        );
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.transmural_and_slope(self.volume0_m3 * mid.exp()).0 < p_pa {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.volume0_m3 * (0.5 * (lo + hi)).exp()
    }
}

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NodeKind {
    /// Lines meet and hold no blood between them: the flows in and out balance.
    Junction,
    /// A compliant compartment of blood.
    Sinus(SinusLaw),
}

/// Which end of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum End {
    /// s = 0: the line's flow enters here from the node.
    Distal,
    /// s = length: the line's flow leaves here into the node.
    Proximal,
}

/// A line's end joined to a node.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// The line, by index.
    pub line: usize,
    /// Its end.
    pub end: End,
    /// The node, by index.
    pub node: usize,
    /// The resistance between the node and the end cell's centre, Pa s/m^3 (0: static
    /// pressure continuity).
    pub resistance_pa_s_m3: f64,
}

/// The state of a network: each line's, and each node's unknown (a junction's pressure, Pa; a
/// sinus' volume, m^3).
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkState {
    /// Each line's state.
    pub lines: Vec<State>,
    /// Each node's unknown.
    pub nodes: Vec<f64>,
}

/// A network's lines, nodes and joints, discretised, with the scratch of its steps.
#[derive(Debug, Clone)]
pub struct NetworkFlow {
    lines: Vec<VeinFlow>,
    nodes: Vec<NodeKind>,
    joints: Vec<Joint>,
    /// The scale of each node's unknown in Newton's test (a pressure: its lines' K_p; a volume:
    /// V0).
    node_scales: Vec<f64>,
    /// The last accepted step: its start, its end and its length (s), for the next step's
    /// first guess.
    last_step: Option<(NetworkState, NetworkState, f64)>,
}

/// Writes, at a time (s), each line's external pressure per cell and each node's, Pa.
pub type ExternalPressures<'a> = dyn FnMut(f64, &mut [Vec<f64>], &mut [f64]) + 'a;

/// Each line's sensitivities of its Newton update to its joined ends' node pressures: (joint
/// index, the update per pascal) per joined end.
type Sensitivities = Vec<Vec<(usize, Vec<f64>)>>;

/// What [`NetworkFlow::advance`] did over its interval.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NetworkAdvance {
    /// Steps accepted.
    pub steps: usize,
    /// Steps refused by Newton and halved.
    pub rejected: usize,
    /// Newton iterations of the accepted steps.
    pub iterations: usize,
    /// Volume in through the lines' own inlets, m^3.
    pub inflow_m3: f64,
    /// Volume out through the lines' own outlets, m^3.
    pub outflow_m3: f64,
    /// Each line's volume in at its distal end and out at its proximal end, m^3.
    pub ends_m3: Vec<[f64; 2]>,
}

/// What a network step did.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkReport {
    /// Newton iterations.
    pub iterations: usize,
    /// Volume in through the lines' own inlets over the step, m^3.
    pub inflow_m3: f64,
    /// Volume out through the lines' own outlets over the step, m^3.
    pub outflow_m3: f64,
    /// Each line's volume in at its distal end and out at its proximal end over the step, m^3.
    pub ends_m3: Vec<[f64; 2]>,
}

impl NetworkFlow {
    /// The network of `lines` (each discretised already, theta = 1), `nodes` and `joints`. A
    /// line's end joined to a node ignores the line's own inlet or outlet.
    pub fn try_new(
        lines: Vec<VeinFlow>,
        nodes: Vec<NodeKind>,
        joints: Vec<Joint>,
    ) -> Result<Self, VeinError> {
        let invalid = |s: String| Err(VeinError::Invalid(s));
        for (l, line) in lines.iter().enumerate() {
            if line.settings.theta != 1.0 {
                return invalid(format!(
                    "line {l}: a network steps by backward Euler (theta 1)"
                ));
            }
        }
        let mut seen = vec![[false; 2]; lines.len()];
        let mut node_scales = vec![0.0f64; nodes.len()];
        for j in &joints {
            if j.line >= lines.len() || j.node >= nodes.len() {
                return invalid(format!(
                    "a joint names line {} or node {}, which do not exist",
                    j.line, j.node
                ));
            }
            if !(j.resistance_pa_s_m3 >= 0.0 && j.resistance_pa_s_m3.is_finite()) {
                return invalid(format!(
                    "the joint of line {} has a resistance of {}",
                    j.line, j.resistance_pa_s_m3
                ));
            }
            let e = j.end as usize;
            if seen[j.line][e] {
                return invalid(format!("line {}'s {:?} end is joined twice", j.line, j.end));
            }
            seen[j.line][e] = true;
            node_scales[j.node] = node_scales[j.node].max(lines[j.line].vein().law.stiffness_pa);
        }
        for (k, node) in nodes.iter().enumerate() {
            let joined = joints.iter().filter(|j| j.node == k).count();
            if joined == 0 {
                return invalid(format!("node {k} joins no line"));
            }
            match node {
                NodeKind::Junction if joined < 2 => {
                    return invalid(format!(
                        "junction {k} joins one line end only: it would hold its flow at zero"
                    ));
                }
                NodeKind::Sinus(law) => {
                    if !(law.volume0_m3 > 0.0
                        && law.stiffness_pa > 0.0
                        && law.n1 > 0.0
                        && law.n2 > 0.0)
                    {
                        return invalid(format!(
                            "sinus {k}: its law must have positive V0, K, n1 and n2"
                        ));
                    }
                    node_scales[k] = law.volume0_m3;
                }
                NodeKind::Junction => {}
            }
        }
        Ok(NetworkFlow {
            lines,
            nodes,
            joints,
            node_scales,
            last_step: None,
        })
    }

    /// The lines.
    pub fn lines(&self) -> &[VeinFlow] {
        &self.lines
    }

    /// The nodes.
    pub fn nodes(&self) -> &[NodeKind] {
        &self.nodes
    }

    /// The blood volume of the network (its lines and its sinuses), m^3.
    pub fn volume_m3(&self, state: &NetworkState) -> f64 {
        let lines: f64 = (self.lines.iter().zip(&state.lines))
            .map(|(l, s)| l.volume_m3(s))
            .sum();
        let sinuses: f64 = (self.nodes.iter().zip(&state.nodes))
            .filter(|(n, _)| matches!(n, NodeKind::Sinus(_)))
            .map(|(_, v)| v)
            .sum();
        lines + sinuses
    }

    /// Node `k`'s pressure at its unknown `x` under external pressure `external_pa` (a
    /// sinus'; a junction's is its unknown), with d p / d x.
    fn node_pressure(&self, k: usize, x: f64, external_pa: f64) -> (f64, f64) {
        match self.nodes[k] {
            NodeKind::Junction => (x, 1.0),
            NodeKind::Sinus(law) => {
                let (p, dp) = law.transmural_and_slope(x);
                (external_pa + p, dp)
            }
        }
    }

    /// One backward-Euler step of `dt_s` from `state`: `external_pa[l]` the external pressure
    /// per cell of line l at the step's end, `node_external_pa[k]` that at node k (a sinus'
    /// centre; ignored at a junction). On failure the state is left as it was.
    pub fn step(
        &mut self,
        state: &mut NetworkState,
        dt_s: f64,
        external_pa: &[Vec<f64>],
        node_external_pa: &[f64],
    ) -> Result<NetworkReport, VeinError> {
        for (line, s) in self.lines.iter_mut().zip(&state.lines) {
            for (f, open) in line.valve_open.iter_mut().enumerate() {
                if let Some(open) = open {
                    *open = s.flow_m3_s(f) >= 0.0;
                }
            }
        }
        let valves: usize = self.lines.iter().map(|l| l.vein().valves_m.len()).sum();
        let mut iterations = 0;
        let guess = self.predict(state, dt_s);
        for _ in 0..=2 * valves + 1 {
            let mut trial = guess.clone();
            iterations += self.newton(state, &mut trial, dt_s, external_pa, node_external_pa)?;
            let mut turned = false;
            for (line, s) in self.lines.iter_mut().zip(&trial.lines) {
                for (f, open) in line.valve_open.iter_mut().enumerate() {
                    if let Some(open) = open {
                        let q = s.flow_m3_s(f);
                        if (*open && q < 0.0) || (!*open && q > 0.0) {
                            *open = !*open;
                            turned = true;
                        }
                    }
                }
            }
            if !turned {
                let mut report = NetworkReport {
                    iterations,
                    inflow_m3: 0.0,
                    outflow_m3: 0.0,
                    ends_m3: Vec::with_capacity(trial.lines.len()),
                };
                for (l, s) in trial.lines.iter().enumerate() {
                    let n = s.cells();
                    report
                        .ends_m3
                        .push([dt_s * s.flow_m3_s(0), dt_s * s.flow_m3_s(n)]);
                    if !self.is_joined(l, End::Distal) {
                        report.inflow_m3 += dt_s * s.flow_m3_s(0);
                    }
                    if !self.is_joined(l, End::Proximal) {
                        report.outflow_m3 += dt_s * s.flow_m3_s(n);
                    }
                }
                let before = std::mem::replace(state, trial);
                self.last_step = Some((before, state.clone(), dt_s));
                return Ok(report);
            }
        }
        Err(VeinError::ValvesUnsettled)
    }

    /// From `state` at `t0_s` to `t1_s` in steps of at most the interval: a step Newton
    /// refuses is halved (down to 1e-6 of the interval) and the step grows back by doubling
    /// after one that converged in a few iterations. `external` writes, at a time, each line's
    /// external pressure per cell and each node's. On failure the state is where the last
    /// accepted step left it.
    pub fn advance(
        &mut self,
        state: &mut NetworkState,
        t0_s: f64,
        t1_s: f64,
        external: &mut ExternalPressures<'_>,
    ) -> Result<NetworkAdvance, VeinError> {
        let mut report = NetworkAdvance {
            ends_m3: vec![[0.0; 2]; self.lines.len()],
            ..NetworkAdvance::default()
        };
        let mut lines: Vec<Vec<f64>> = self.lines.iter().map(|l| vec![0.0; l.cells()]).collect();
        let mut nodes = vec![0.0; self.nodes.len()];
        let (steps, rejected) = stepping::over_interval(t0_s, t1_s, &mut |t, end| {
            external(end, &mut lines, &mut nodes);
            let r = self.step(state, end - t, &lines, &nodes)?;
            report.iterations += r.iterations;
            report.inflow_m3 += r.inflow_m3;
            report.outflow_m3 += r.outflow_m3;
            for (sum, e) in report.ends_m3.iter_mut().zip(&r.ends_m3) {
                sum[0] += e[0];
                sum[1] += e[1];
            }
            Ok(r.iterations)
        })?;
        (report.steps, report.rejected) = (steps, rejected);
        Ok(report)
    }

    /// The steady state under constant external pressures (each line's per cell, each
    /// node's), from `state`: steps doubling from 1 ms (a refused one halved, growing again
    /// after three that converged) until a step of at least 1000 s changes nothing beyond
    /// Newton's tolerance. Returns the steps.
    pub fn relax(
        &mut self,
        state: &mut NetworkState,
        external_pa: &[Vec<f64>],
        node_external_pa: &[f64],
    ) -> Result<usize, VeinError> {
        let tolerance = self.lines.first().map_or(1e-9, |l| l.settings.tolerance);
        stepping::to_rest(tolerance, &mut |dt_s| {
            let before = state.clone();
            self.step(state, dt_s, external_pa, node_external_pa)?;
            Ok(self.change(&before, state))
        })
    }

    /// The largest change between two states, each unknown against its scale (a line's area
    /// against A0, its flow against A0 c0, a junction's pressure against its lines' K_p, a
    /// sinus' volume against V0).
    pub fn change(&self, a: &NetworkState, b: &NetworkState) -> f64 {
        let mut largest: f64 = 0.0;
        for (l, line) in self.lines.iter().enumerate() {
            let (a_scale, q_scale) = line.scales;
            for i in 0..line.cells() {
                let d = (a.lines[l].area_m2(i) - b.lines[l].area_m2(i)).abs();
                largest = largest.max(d / a_scale);
            }
            for f in 0..=line.cells() {
                let d = (a.lines[l].flow_m3_s(f) - b.lines[l].flow_m3_s(f)).abs();
                largest = largest.max(d / q_scale);
            }
        }
        for (k, scale) in self.node_scales.iter().enumerate() {
            largest = largest.max((a.nodes[k] - b.nodes[k]).abs() / scale);
        }
        largest
    }

    /// The first guess of a step of `dt_s` from `state`: the last step's rate carried on when
    /// that step ended at `state`, else `state`. Newton then starts a step's length squared,
    /// not a step's length, from its solution (docs/model.md section 9).
    fn predict(&self, state: &NetworkState, dt_s: f64) -> NetworkState {
        match self.last_step.as_ref().filter(|(_, end, _)| end == state) {
            Some((start, end, h)) => self.extrapolate(start, end, dt_s / h),
            None => state.clone(),
        }
    }

    /// `end + r (end - start)`: the state carried on at the rate it went from `start` to `end`,
    /// for `r` times that step's length; each area and sinus volume kept above half of its
    /// value at `end`.
    fn extrapolate(&self, start: &NetworkState, end: &NetworkState, r: f64) -> NetworkState {
        let mut guess = end.clone();
        let lines = start.lines.iter().zip(&end.lines);
        for (g, (a, b)) in guess.lines.iter_mut().zip(lines) {
            g.extrapolate(a, b, r);
        }
        let nodes = start.nodes.iter().zip(&end.nodes).zip(&self.nodes);
        for (g, ((a, b), kind)) in guess.nodes.iter_mut().zip(nodes) {
            *g = b + r * (b - a);
            if let NodeKind::Sinus(_) = kind {
                *g = g.max(0.5 * b);
            }
        }
        guess
    }

    fn is_joined(&self, line: usize, end: End) -> bool {
        self.joints.iter().any(|j| j.line == line && j.end == end)
    }

    /// Newton's method on the step's equations, from `trial` into `trial`; the iterations.
    fn newton(
        &mut self,
        old: &NetworkState,
        trial: &mut NetworkState,
        dt_s: f64,
        external_pa: &[Vec<f64>],
        node_external_pa: &[f64],
    ) -> Result<usize, VeinError> {
        let tolerance = self.lines.first().map_or(1e-9, |l| l.settings.tolerance);
        let max_iterations = self.lines.first().map_or(30, |l| l.settings.max_iterations);
        let nodes = self.nodes.len();
        let mut last = f64::INFINITY;
        let mut previous = None;
        for iteration in 1..=max_iterations {
            let pressures: Vec<(f64, f64)> = (0..nodes)
                .map(|k| self.node_pressure(k, trial.nodes[k], node_external_pa[k]))
                .collect();
            let (mut updates, sensitivities) =
                self.linearise(old, trial, dt_s, external_pa, &pressures)?;
            let (mut m, mut rhs) =
                self.node_system(old, trial, dt_s, &pressures, &updates, &sensitivities);
            let dx =
                solve_dense(&mut m, &mut rhs, nodes).ok_or(VeinError::Singular { column: 0 })?;
            // Damped so no area or sinus volume falls below a tenth of itself at once.
            let mut lambda: f64 = 1.0;
            let mut line_updates = Vec::with_capacity(self.lines.len());
            for (l, line) in self.lines.iter().enumerate() {
                let mut d = std::mem::take(&mut updates[l]);
                for (ji, s) in &sensitivities[l] {
                    let k = self.joints[*ji].node;
                    let dp = pressures[k].1 * dx[k];
                    d.iter_mut().zip(s).for_each(|(d, s)| *d += s * dp);
                }
                for i in 0..line.cells() {
                    let (a, da) = (trial.lines[l].area_m2(i), d[2 * i + 1]);
                    if a + da < 0.1 * a {
                        lambda = lambda.min(0.9 * a / -da);
                    }
                }
                line_updates.push(d);
            }
            for k in 0..nodes {
                if let NodeKind::Sinus(_) = self.nodes[k] {
                    let v = trial.nodes[k];
                    if v + dx[k] < 0.1 * v {
                        lambda = lambda.min(0.9 * v / -dx[k]);
                    }
                }
            }
            let mut update: f64 = 0.0;
            for (l, d) in line_updates.iter().enumerate() {
                let (a_scale, q_scale) = self.lines[l].scales;
                update = update.max(trial.lines[l].add(d, lambda, (a_scale, q_scale)));
            }
            for k in 0..nodes {
                trial.nodes[k] += lambda * dx[k];
                update = update.max((lambda * dx[k]).abs() / self.node_scales[k]);
            }
            if !update.is_finite() {
                return Err(VeinError::NotConverged {
                    iterations: iteration,
                    update,
                });
            }
            last = update;
            if lambda == 1.0 {
                if stepping::newton_converged(update, previous, tolerance) {
                    return Ok(iteration);
                }
                previous = Some(update);
            } else {
                previous = None;
            }
        }
        Err(VeinError::NotConverged {
            iterations: max_iterations,
            update: last,
        })
    }

    /// Each line's Newton update at the nodes' present `pressures` (Pa, with dp/dx), and its
    /// sensitivity to each joined end's node pressure (by joint index).
    fn linearise(
        &mut self,
        old: &NetworkState,
        trial: &NetworkState,
        dt_s: f64,
        external_pa: &[Vec<f64>],
        pressures: &[(f64, f64)],
    ) -> Result<(Vec<Vec<f64>>, Sensitivities), VeinError> {
        let mut updates = Vec::with_capacity(self.lines.len());
        let mut sensitivities: Sensitivities = vec![Vec::new(); self.lines.len()];
        for (l, line) in self.lines.iter_mut().enumerate() {
            line.node_ends = [None, None];
            for j in self.joints.iter().filter(|j| j.line == l) {
                line.node_ends[j.end as usize] = Some((pressures[j.node].0, j.resistance_pa_s_m3));
            }
            let y = &trial.lines[l];
            let mut residual = line.residual(&old.lines[l], y, dt_s, &external_pa[l]);
            // One factorisation for the update and every joined end's sensitivity, solved
            // side by side.
            line.factor_update(dt_s)
                .map_err(|s| VeinError::Singular { column: s.column })?;
            let rows = 2 * line.cells() + 1;
            let mut ends = [vec![0.0; rows], vec![0.0; rows]];
            let joined: Vec<(usize, usize)> = (self.joints.iter().enumerate())
                .filter(|(_, j)| j.line == l)
                .map(|(ji, j)| {
                    // d g / d p_node is +1 at a distal end's row, -1 at a proximal one's; the
                    // update's sensitivity is -J^-1 of it.
                    let (row, dg) = match j.end {
                        End::Distal => (0, 1.0),
                        End::Proximal => (rows - 1, -1.0),
                    };
                    ends[j.end as usize][row] = -dg;
                    (ji, j.end as usize)
                })
                .collect();
            let [distal, proximal] = &mut ends;
            line.apply_updates([&mut residual, distal, proximal], dt_s);
            updates.push(residual);
            for (ji, end) in joined {
                sensitivities[l].push((ji, std::mem::take(&mut ends[end])));
            }
        }
        Ok((updates, sensitivities))
    }

    /// The nodes' mass balances linearised in their unknowns, as (row-major matrix, right-hand
    /// side): `(V(x) - V(x_old)) / dt` equals the sum of the flows in, each end's flow after its
    /// line's update `d0 + sum_e' s_e' dp_e'`.
    fn node_system(
        &self,
        old: &NetworkState,
        trial: &NetworkState,
        dt_s: f64,
        pressures: &[(f64, f64)],
        updates: &[Vec<f64>],
        sensitivities: &[Vec<(usize, Vec<f64>)>],
    ) -> (Vec<f64>, Vec<f64>) {
        let nodes = self.nodes.len();
        let mut m = vec![0.0; nodes * nodes];
        let mut rhs = vec![0.0; nodes];
        for k in 0..nodes {
            if let NodeKind::Sinus(_) = self.nodes[k] {
                m[k * nodes + k] = 1.0 / dt_s;
                rhs[k] = -(trial.nodes[k] - old.nodes[k]) / dt_s;
            }
        }
        for j in &self.joints {
            let l = j.line;
            let rows = 2 * self.lines[l].cells() + 1;
            let (row, into_node) = match j.end {
                End::Distal => (0, -1.0),
                End::Proximal => (rows - 1, 1.0),
            };
            let q = trial.lines[l].flow_m3_s(row / 2) + updates[l][row];
            rhs[j.node] += into_node * q;
            for (ji, s) in &sensitivities[l] {
                let other = self.joints[*ji].node;
                m[j.node * nodes + other] -= into_node * s[row] * pressures[other].1;
            }
        }
        (m, rhs)
    }
}

/// Gaussian elimination with partial pivoting of the `n` x `n` row-major `m` against `b`; None
/// when a pivot vanishes.
fn solve_dense(m: &mut [f64], b: &mut [f64], n: usize) -> Option<Vec<f64>> {
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i * n + c].abs().total_cmp(&m[j * n + c].abs()))?;
        if m[p * n + c] == 0.0 || !m[p * n + c].is_finite() {
            return None;
        }
        if p != c {
            for k in 0..n {
                m.swap(p * n + k, c * n + k);
            }
            b.swap(p, c);
        }
        for r in c + 1..n {
            let f = m[r * n + c] / m[c * n + c];
            for k in c..n {
                m[r * n + k] -= f * m[c * n + k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| m[r * n + k] * x[k]).sum();
        x[r] = (b[r] - s) / m[r * n + r];
    }
    Some(x)
}
