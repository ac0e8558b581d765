//! The sleeve's cycles, as the venous figures split a run, from a bundled study's schedule.

use cuffsim_tissue::venous::{SleeveCycle, sleeve_cycles};

/// Three bladders 1 s apart, cycles of 10 + 5 + 5 s: the sleeve's cycles start when
/// bladder 1 starts its own (0, 20, 40 s) and the last runs to the run's end; a run cut at
/// 50 s leaves the third incomplete (bladder 3 deflates until 62 s), one of 100 s has all
/// three complete, the last to 100 s.
#[test]
fn the_sleeve_cycles_split_at_the_first_bladders_starts() {
    let bladders: Vec<cuffsim_dynamics::Bladder> = (0..3)
        .map(|k| {
            let mut b = cuffsim_study::resolve_str(
                std::path::Path::new("t.toml"),
                include_str!("../../../../studies/paper-phantom-lumped.toml"),
            )
            .unwrap()
            .bladders[0]
                .clone();
            b.schedule = cuffsim_pneumatics::Schedule {
                inflate_s: 10.0,
                hold_s: 5.0,
                deflate_s: 5.0,
                cycles: 3,
                delay_s: k as f64,
            };
            b
        })
        .collect();
    let cycle = |cycle, start_s, end_s, complete| SleeveCycle {
        cycle,
        start_s,
        end_s,
        complete,
    };
    let times = |end: f64| vec![0.0, 0.5 * end, end];
    assert_eq!(
        sleeve_cycles(&bladders, &times(50.0)),
        [
            cycle(1, 0.0, 20.0, true),
            cycle(2, 20.0, 40.0, true),
            cycle(3, 40.0, 50.0, false)
        ]
    );
    assert_eq!(
        sleeve_cycles(&bladders, &times(100.0)),
        [
            cycle(1, 0.0, 20.0, true),
            cycle(2, 20.0, 40.0, true),
            cycle(3, 40.0, 100.0, true)
        ]
    );
    // Cut inside the first cycle: one incomplete cycle.
    assert_eq!(
        sleeve_cycles(&bladders, &times(12.0)),
        [cycle(1, 0.0, 12.0, false)]
    );
}
