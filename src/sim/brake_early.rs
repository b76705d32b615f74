//! Driver mistakes of the simulator (beside the departures from the limit in
//! `driver.rs`), for tests of the where-the-time-went analysis: a
//! driver who brakes `metres` early into the corner at `corner_s_m`. The nominal
//! (minimum-time) profile's braking curve into that corner is moved back by `metres`, and
//! the car then holds the corner's minimum speed up to where the nominal profile reaches
//! it; the profile is solved again with that curve as a speed cap, so every other part of
//! the lap stays as it was and the telemetry (a_long, throttle, brake) follows the cap.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::qss::{QssProfile, Regime};

/// Brake `metres` early into the corner at `corner_s_m` (distance from the line) on every
/// flying lap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrakeEarly {
    pub corner_s_m: f64,
    pub metres: f64,
}

impl FromStr for BrakeEarly {
    type Err = String;

    /// `CORNER_S:METRES`, e.g. `2300:15`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| format!("expected CORNER_S:METRES, got '{s}'"))?;
        let num = |x: &str, what: &str| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("{what} '{x}' is not a number ≥ 0"))
        };
        let b = BrakeEarly {
            corner_s_m: num(a, "corner distance")?,
            metres: num(b, "metres")?,
        };
        if b.metres <= 0.0 {
            return Err(format!("metres must be > 0 in '{s}'"));
        }
        Ok(b)
    }
}

/// How far around `corner_s_m` the corner's minimum speed is looked for [m].
const SEARCH_M: f64 = 150.0;

/// Speed caps (per node of the session profile) that make the driver brake early at
/// `m` into the corner nearest `corner` on each lap that starts at one of `lap_starts`
/// (node indices, each followed by `n` nodes of that lap); `None` when the profile does
/// not brake for a corner there.
pub fn brake_early_caps(
    prof: &QssProfile,
    step: f64,
    n: usize,
    lap_starts: &[usize],
    m: &BrakeEarly,
    caps: &mut [f64],
) -> Result<(), String> {
    let c = (m.corner_s_m / step).round() as usize;
    let w = (SEARCH_M / step).round() as usize;
    let dn = (m.metres / step).round().max(1.0) as usize;
    for &start in lap_starts {
        let lo = start + c.saturating_sub(w);
        let hi = (start + c + w).min(start + n - 1);
        let kmin = (lo..=hi)
            .min_by(|&a, &b| prof.v[a].total_cmp(&prof.v[b]))
            .ok_or("empty search window")?;
        let mut kb = kmin;
        while kb > start && prof.regime[kb - 1] != Regime::Brake && kmin - kb < w {
            kb -= 1;
        }
        if kb == start || prof.regime[kb - 1] != Regime::Brake {
            return Err(format!(
                "the car does not brake for a corner within {SEARCH_M} m of s = {} m",
                m.corner_s_m
            ));
        }
        while kb > start && prof.regime[kb - 1] == Regime::Brake {
            kb -= 1;
        }
        // The braking curve kb..kmin moved back by dn nodes, then the minimum speed held.
        let first = kb.saturating_sub(dn).max(start);
        for (j, cap) in caps.iter_mut().enumerate().take(kmin + 1).skip(first) {
            *cap = cap.min(prof.v[(j + dn).min(kmin)]);
        }
    }
    Ok(())
}
