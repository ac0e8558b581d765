//! A perceptually ordered colour map (viridis, by its published stops) and per-series colours.

/// Viridis at 0, 0.25, 0.5, 0.75, 1.
const STOPS: [[f64; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
];

/// The colour of `x` in [0, 1] (clamped), RGBA.
pub fn viridis(x: f64) -> [u8; 4] {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = x * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let f = s - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2), 255]
}

/// A distinct line colour for series `k` of `n` (hues around the circle).
pub fn line(k: usize, n: usize) -> [u8; 4] {
    let h = k as f64 / n.max(1) as f64;
    // HSV to RGB at S = 0.75, V = 0.9.
    let (s, v) = (0.75, 0.9);
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match i as i64 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [
        (r * 255.0).round() as u8,
        (g * 255.0).round() as u8,
        (b * 255.0).round() as u8,
        255,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_hits_its_stops_and_clamps() {
        assert_eq!(viridis(0.0), [68, 1, 84, 255]);
        assert_eq!(viridis(1.0), [253, 231, 37, 255]);
        assert_eq!(viridis(0.5), [33, 145, 140, 255]);
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        let lines: Vec<_> = (0..6).map(|k| line(k, 6)).collect();
        for a in 0..6 {
            for b in a + 1..6 {
                assert_ne!(lines[a], lines[b]);
            }
        }
    }
}
