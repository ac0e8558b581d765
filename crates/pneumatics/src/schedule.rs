//! The inflate / hold / deflate cycle of one bladder (docs/model.md section 2; the paper's 20-10-8 s).

use serde::{Deserialize, Serialize};

/// What the valves of a bladder do at a moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Before the bladder's start delay: valves closed, the bladder at rest.
    Idle,
    /// Inflation by the pump or the supply.
    Inflate,
    /// Valves closed (a leak orifice may vent).
    Hold,
    /// Exhaust open to atmosphere (also after the last cycle).
    Deflate,
}

/// The timing of one bladder: `cycles` repetitions of inflate, hold, deflate, starting at
/// `delay_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Inflation duration, s.
    pub inflate_s: f64,
    /// Hold duration, s.
    pub hold_s: f64,
    /// Deflation duration, s.
    pub deflate_s: f64,
    /// Number of cycles (at least 1).
    pub cycles: u32,
    /// Start delay of this bladder, s (sequential compression: distal first).
    pub delay_s: f64,
}

impl Schedule {
    /// Duration of one cycle, s.
    pub fn period_s(&self) -> f64 {
        self.inflate_s + self.hold_s + self.deflate_s
    }

    /// Time at which the last deflation of this bladder ends, s.
    pub fn end_s(&self) -> f64 {
        self.delay_s + f64::from(self.cycles) * self.period_s()
    }

    /// Start time of cycle `c` (0-based), s.
    pub fn cycle_start_s(&self, c: u32) -> f64 {
        self.delay_s + f64::from(c) * self.period_s()
    }

    /// Every time at which this bladder's phase changes, in increasing order (zero-length phases
    /// give repeated times, which callers merge).
    pub fn boundaries(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(1 + 3 * self.cycles as usize);
        out.push(self.delay_s);
        for c in 0..self.cycles {
            let s = self.cycle_start_s(c);
            out.push(s + self.inflate_s);
            out.push(s + self.inflate_s + self.hold_s);
            out.push(s + self.period_s());
        }
        out
    }

    /// The phase and the cycle (0-based) in force at time `t`. Boundaries belong to the phase
    /// that starts there. After the last cycle the exhaust stays open (`Deflate`, last cycle).
    pub fn phase_at(&self, t: f64) -> (Phase, u32) {
        if t < self.delay_s {
            return (Phase::Idle, 0);
        }
        let period = self.period_s();
        let rel = t - self.delay_s;
        let c = if period > 0.0 {
            (rel / period).floor()
        } else {
            f64::INFINITY
        };
        if c >= f64::from(self.cycles) {
            return (Phase::Deflate, self.cycles - 1);
        }
        let c = c as u32;
        let within = t - self.cycle_start_s(c);
        let phase = if within < self.inflate_s {
            Phase::Inflate
        } else if within < self.inflate_s + self.hold_s {
            Phase::Hold
        } else {
            Phase::Deflate
        };
        (phase, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_cycle_phases_and_boundaries() {
        let s = Schedule {
            inflate_s: 20.0,
            hold_s: 10.0,
            deflate_s: 8.0,
            cycles: 2,
            delay_s: 3.0,
        };
        assert_eq!(s.period_s(), 38.0);
        assert_eq!(s.end_s(), 79.0);
        assert_eq!(
            s.boundaries(),
            vec![3.0, 23.0, 33.0, 41.0, 61.0, 71.0, 79.0]
        );
        assert_eq!(s.phase_at(0.0), (Phase::Idle, 0));
        assert_eq!(s.phase_at(3.0), (Phase::Inflate, 0));
        assert_eq!(s.phase_at(22.999), (Phase::Inflate, 0));
        assert_eq!(s.phase_at(23.0), (Phase::Hold, 0));
        assert_eq!(s.phase_at(35.0), (Phase::Deflate, 0));
        assert_eq!(s.phase_at(41.0), (Phase::Inflate, 1));
        assert_eq!(s.phase_at(75.0), (Phase::Deflate, 1));
        assert_eq!(s.phase_at(100.0), (Phase::Deflate, 1));
    }
}
