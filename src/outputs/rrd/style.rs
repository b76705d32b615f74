//! Colours of the recording: one per series (measured, P1, P3, power-unit parts), the
//! grip-limited state lanes, and the colour maps for speed (turbo) and Δv (diverging).

use rerun::Color;

use crate::lap::LapTable;

pub(super) const MEASURED: [u8; 3] = [225, 225, 225];
pub(super) const P1: [u8; 3] = [255, 140, 30];
pub(super) const P3: [u8; 3] = [40, 175, 255];
pub(super) const ENGINE: [u8; 3] = [235, 70, 70];
pub(super) const MGUK: [u8; 3] = [70, 205, 95];
pub(super) const MGUH: [u8; 3] = [180, 125, 240];
pub(super) const BRAKES: [u8; 3] = [245, 205, 50];
pub(super) const GRID: [u8; 3] = [110, 110, 110];
pub(super) const GRIP: [u8; 3] = [230, 80, 60];
pub(super) const FREE: [u8; 3] = [70, 70, 80];
pub(super) const GL_STATE: &str = "grip-limited";
pub(super) const FREE_STATE: &str = "not grip-limited";

pub(super) fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// The label and colour of a problem.
pub(super) fn problem_style(problem: &str) -> (&'static str, [u8; 3]) {
    if problem == "p3" {
        ("P3", P3)
    } else {
        ("P1", P1)
    }
}

/// `c` scaled towards black (f < 1) or white (f > 1).
pub(super) fn shade(c: [u8; 3], f: f64) -> [u8; 3] {
    c.map(|x| {
        let x = x as f64;
        let y = if f <= 1.0 {
            x * f
        } else {
            x + (255.0 - x) * (f - 1.0)
        };
        y.round().clamp(0.0, 255.0) as u8
    })
}

/// The turbo colour map at t ∈ [0, 1] (polynomial fit by A. Mikhailov), restricted to its
/// part from blue to dark red: its near-black ends would vanish on the viewer's background.
pub fn turbo(t: f64) -> [u8; 3] {
    let t = if t.is_finite() {
        0.1 + 0.85 * t.clamp(0.0, 1.0)
    } else {
        0.1
    };
    let poly = |c: [f64; 6]| {
        let v = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    [
        poly([
            0.135_721_38,
            4.615_392_6,
            -42.660_322_58,
            132.131_082_34,
            -152.942_393_96,
            59.286_379_43,
        ]),
        poly([
            0.091_402_61,
            2.194_188_39,
            4.842_966_58,
            -14.185_033_33,
            4.277_298_57,
            2.829_566_04,
        ]),
        poly([
            0.106_673_3,
            12.641_946_08,
            -60.582_048_36,
            110.362_767_71,
            -89.903_109_12,
            27.348_249_73,
        ]),
    ]
}

/// Diverging colours for Δv: blue where the measurement is faster (Δv < 0), grey at 0, red
/// where the optimum is faster (Δv > 0); saturated at ±`limit`.
pub fn diverging(dv: f64, limit: f64) -> [u8; 3] {
    const NEG: [f64; 3] = [50.0, 120.0, 255.0];
    const MID: [f64; 3] = [215.0, 215.0, 215.0];
    const POS: [f64; 3] = [255.0, 45.0, 45.0];
    let u = if limit > 0.0 && dv.is_finite() {
        (dv / limit).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let (end, f) = if u < 0.0 { (NEG, -u) } else { (POS, u) };
    [0, 1, 2].map(|i| (MID[i] + (end[i] - MID[i]) * f).round() as u8)
}

/// Speed range used for the colour scale of speeds (rounded out to 5 m/s).
pub(super) fn speed_range(t: &LapTable) -> (f64, f64) {
    let (lo, hi) = t
        .gl_samples
        .iter()
        .map(|p| p.v)
        .chain(t.v_mps.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() && hi > lo {
        ((lo / 5.0).floor() * 5.0, (hi / 5.0).ceil() * 5.0)
    } else {
        (0.0, 100.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_maps_span_their_ends() {
        assert_eq!(diverging(0.0, 2.0), [215, 215, 215]);
        assert_eq!(diverging(5.0, 2.0), [255, 45, 45]);
        assert_eq!(diverging(-5.0, 2.0), [50, 120, 255]);
        assert_eq!(diverging(f64::NAN, 2.0), [215, 215, 215]);
        let (lo, hi) = (turbo(0.0), turbo(1.0));
        assert!(lo[2] > lo[0], "turbo starts blue: {lo:?}");
        assert!(hi[0] > hi[2], "turbo ends red: {hi:?}");
        assert_eq!(turbo(f64::NAN), turbo(0.0));
    }
}
