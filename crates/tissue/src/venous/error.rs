//! Why the vein flow of a run could not be computed: an input at fault (a station or a sinus
//! outside the tissue, a probe rest too short) or the computation (a flow Newton could not
//! step).

use cuffsim_veins::VeinError;

/// Why the vein flow could not be run.
#[derive(Debug, thiserror::Error)]
pub enum VenousError {
    /// A station outside the tissue (input: the line's points).
    #[error(
        "vein line `{0}` leaves the tissue at {1:.4} m from its distal end, at ({2:.4}, {3:.4}, {4:.4}) m"
    )]
    Outside(String, f64, f64, f64, f64),
    /// A refill-timed schedule's probe cycle ended before the veins refilled (input: its
    /// `deflate`).
    #[error(
        "refill-timed schedule: the veins had not refilled when the probe cycle's {rest_s:.1} s rest ended; lengthen schedule.deflate (the longest rest)"
    )]
    NotRefilled {
        /// The probe's rest after the compression, s.
        rest_s: f64,
    },
    /// A refill sensor's bladder that cannot sense the refill (input: the schedule or
    /// `schedule.sensing_bladder`).
    #[error("refill-timed schedule: bladder {bladder} cannot sense the veins' refill: {why}")]
    Sensing {
        /// The bladder, 1-based.
        bladder: usize,
        /// Why.
        why: String,
    },
    /// The sensing bladder's pressure and the veins it presses did not settle together.
    #[error(
        "refill-timed schedule: bladder {bladder}'s sealed pressure and the veins' refill under it did not converge in {iterations} iterations"
    )]
    SensingDiverged {
        /// The bladder, 1-based.
        bladder: usize,
        /// The iterations taken.
        iterations: usize,
    },
    /// A sinus' centre outside the tissue (input: its point).
    #[error("sinus `{0}`: its point lies outside the tissue")]
    SinusOutside(String),
    /// A station in a rod's elements (input: the line's points, or the rod): the name, the
    /// arc length and point as [`VenousError::Outside`]'s, then the rod's name.
    #[error(
        "vein line `{0}` passes through rod `{5}` at {1:.4} m from its distal end, at ({2:.4}, {3:.4}, {4:.4}) m: the mesh gives the rod every element whose centroid lies inside it, so keep a vein an element's size clear of it or refine the mesh"
    )]
    InRod(String, f64, f64, f64, f64, String),
    /// A sinus' centre in a rod's elements (input: its point): the sinus, the rod.
    #[error("sinus `{0}`: its point lies in rod `{1}`'s elements")]
    SinusInRod(String, String),
    /// The network's flow failed even on small steps.
    #[error(
        "the vein network could not be stepped past t = {time_s:.6} s: {source}{}",
        choked_note(.choked)
    )]
    Network {
        /// Where it stopped.
        time_s: f64,
        /// Why.
        source: VeinError,
        /// The vein that had choked before it, if one had.
        choked: Option<Choked>,
    },
    /// The large-strain tissue gave no state at a sample (input: its load range or law).
    #[error("the large-strain tissue's stress at the vein stations at t = {time_s:.6} s: {why}")]
    Tissue {
        /// The sample.
        time_s: f64,
        /// Why.
        why: String,
    },
    /// The flow's Newton iteration failed even on small steps.
    #[error(
        "vein line `{line}`: the flow could not be stepped past t = {time_s:.6} s: {source}{}",
        choked_note(.choked)
    )]
    Flow {
        /// The line.
        line: String,
        /// Where it stopped.
        time_s: f64,
        /// Why.
        source: VeinError,
        /// The line, if it had choked before it.
        choked: Option<Choked>,
    },
}

/// A vein whose blood outran its wave speed (u/c > 1) at the last state the flow reached:
/// choked, past the range of the 1D model (docs/model.md section 9), which is why its Newton
/// step failed next. Said with the failure, so the study can be changed where it matters.
#[derive(Debug, Clone, PartialEq)]
pub struct Choked {
    /// The line.
    pub line: String,
    /// Its largest speed index u/c.
    pub speed_index: f64,
    /// Its narrowest station's A/A0.
    pub area_ratio: f64,
}

fn choked_note(choked: &Option<Choked>) -> String {
    match choked {
        None => String::new(),
        Some(c) => format!(
            "; before it, line `{}` had collapsed to {:.3} of its rest area with its blood at \
             {:.1} times its wave speed: a choked vein (u/c > 1) is past the 1D model's range, \
             and a stiffer or wider vein, or a gentler squeeze, keeps it open; a step that \
             could not follow the collapse shows the same, so rerun on finer samples \
             (`solver.output_interval`) to tell the two apart",
            c.line, c.area_ratio, c.speed_index
        ),
    }
}
