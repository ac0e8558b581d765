//! Resolution of study files: defaults, units, per-bladder lists, and where errors point.

use cuffsim_dynamics::ShellReading;
use cuffsim_pneumatics::Inflation;
use cuffsim_study::resolve_str;
use std::path::Path;

const MINIMAL: &str = r#"
[study]
name = "minimal"

[limb]
radius = "55 mm"
length = "200 mm"

[bladders]
initial_thickness = "3 mm"
wall_stiffness = "1e6 Pa/m"
shell_stiffness = "1e6 Pa/m"

[tissue]
model = "lumped"
stiffness = "5e6 Pa/m"

[orifice]
sonic_conductance = 1.2e-9
critical_ratio = 0.5

[schedule]
mass_flow = "0.3 L/min"
"#;

#[test]
fn a_minimal_study_gets_the_documented_defaults() {
    let s = resolve_str(Path::new("minimal.toml"), MINIMAL).unwrap();
    assert_eq!(s.bladders.len(), 6);
    assert_eq!(s.shell_reading, ShellReading::Series);
    for b in &s.bladders {
        assert_eq!(
            (
                b.schedule.inflate_s,
                b.schedule.hold_s,
                b.schedule.deflate_s
            ),
            (20.0, 10.0, 8.0)
        );
        assert_eq!(b.schedule.cycles, 1);
        assert_eq!(b.schedule.delay_s, 0.0);
        // 0.3 standard L/min at the ISO 8778 density 1.185 kg/m^3.
        let Inflation::Pump { mass_flow_kg_s } = b.valving.inflation else {
            panic!()
        };
        assert!((mass_flow_kg_s - 0.3e-3 / 60.0 * 1.185).abs() < 1e-18);
        // Series shell: s = A / K_sh, K_w = K_a.
        assert!((b.shell_compliance_m3_pa - b.area_m2 / 1e6).abs() < 1e-20);
        assert_eq!(b.wall_stiffness_pa_m, 1e6);
        assert_eq!(b.valving.exhaust.subsonic_index, 0.5);
        assert_eq!(b.valving.exhaust.laminar_ratio, 0.999);
    }
    assert_eq!(s.air.p_atm_pa, 101_325.0);
    assert_eq!(s.reference.density_kg_m3, 1.185);
    // Bands tile the limb: widths 200/6 mm, centres from 16.7 mm to 183.3 mm, A = 2 pi r w.
    let w = 0.2 / 6.0;
    for (k, b) in s.bladder_inputs.iter().enumerate() {
        assert!((b.width_m - w).abs() < 1e-15);
        assert!((b.z_center_m - (k as f64 + 0.5) * w).abs() < 1e-12);
        assert!((b.area_m2 - 2.0 * std::f64::consts::PI * 0.055 * w).abs() < 1e-15);
    }
}

#[test]
fn per_bladder_lists_and_clinical_units() {
    let text = MINIMAL
        .replace("[schedule]\n", "[schedule]\ndelay = [\"0 s\", \"1 s\", \"2 s\", \"3 s\", \"4 s\", \"5 s\"]\nset_pressure = \"45 mmHg\"\n")
        .replace("initial_thickness = \"3 mm\"", "initial_thickness = [1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3]");
    let s = resolve_str(Path::new("x.toml"), &text).unwrap();
    for (k, b) in s.bladders.iter().enumerate() {
        assert_eq!(b.schedule.delay_s, k as f64);
        assert!((b.initial_volume_m3 - b.area_m2 * (k + 1) as f64 * 1e-3).abs() < 1e-18);
        assert!((b.valving.set_pressure_pa.unwrap() - 45.0 * 133.322387415).abs() < 1e-9);
    }
}

#[test]
fn errors_point_at_the_value() {
    let text = MINIMAL.replace("critical_ratio = 0.5", "critical_ratio = 1.5");
    let e = resolve_str(Path::new("x.toml"), &text).unwrap_err();
    let line = text
        .lines()
        .position(|l| l.starts_with("critical_ratio"))
        .unwrap()
        + 1;
    assert_eq!((e.line, e.column), (line, 18), "{e}");
    assert_eq!(e.key, "orifice.critical_ratio");
    assert!(e.message.contains("in (0, 1)"), "{e}");
    // A geometry-free orifice needs C.
    let text = MINIMAL.replace("sonic_conductance = 1.2e-9\n", "");
    let e = resolve_str(Path::new("x.toml"), &text).unwrap_err();
    assert_eq!(e.key, "orifice.sonic_conductance");
    // Bands wider than the limb.
    let text = MINIMAL.replace("initial_thickness", "width = \"40 mm\"\ninitial_thickness");
    let e = resolve_str(Path::new("x.toml"), &text).unwrap_err();
    assert_eq!(e.key, "bladders.width");
    assert!(e.message.contains("240.0 mm"), "{e}");
}
