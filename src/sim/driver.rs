//! How the simulated driver departs from the limit, for testing the grip-limited set and
//! the car identification on laps that look like real driving: stretches driven well
//! inside the grip limit (the driver uses only part of the grip there, throttle and
//! brake modulated accordingly), lift-and-coast before braking zones (off both pedals,
//! the car slowing on its drag), and a throttle sensor that saturates below 1.

use serde::{Deserialize, Serialize};

use super::qss::Regime;
use crate::numeric::rng::Rng;

/// The driver's departures from the limit (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriverOptions {
    /// Share of the session's distance driven well inside the limit (stretches of
    /// [`STRETCH_M`], drawn at random).
    pub inside_fraction: f64,
    /// Share of the grip the driver uses on those stretches.
    pub inside_grip: f64,
    /// Distance coasted (off both pedals) before each braking zone that follows full
    /// throttle [m].
    pub lift_and_coast_m: f64,
    /// The throttle sensor reads at most this (its wide-open reading).
    pub throttle_saturation: f64,
    /// Standard deviation of the throttle sensor's noise (with sensor noise on).
    pub throttle_noise: f64,
}

impl Default for DriverOptions {
    fn default() -> Self {
        DriverOptions {
            inside_fraction: 0.0,
            inside_grip: 0.75,
            lift_and_coast_m: 0.0,
            throttle_saturation: 1.0,
            throttle_noise: 0.0,
        }
    }
}

/// Length of one stretch driven inside the limit [m].
pub const STRETCH_M: f64 = 150.0;

impl DriverOptions {
    /// Checks the ranges.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let ok = (0.0..=1.0).contains(&self.inside_fraction)
            && self.inside_grip > 0.0
            && self.inside_grip <= 1.0
            && self.lift_and_coast_m >= 0.0
            && self.lift_and_coast_m.is_finite()
            && self.throttle_saturation > 0.0
            && self.throttle_saturation <= 1.0
            && self.throttle_noise >= 0.0
            && self.throttle_noise.is_finite();
        if ok {
            Ok(())
        } else {
            Err(format!("invalid driver options: {self:?}"))
        }
    }
}

/// Per node of the session (spacing `step`): whether it lies on a stretch driven inside
/// the limit. Drawn with its own generator, so the rest of the session does not change.
pub fn inside_stretches(n: usize, step: f64, opts: &DriverOptions, seed: u64) -> Vec<bool> {
    if opts.inside_fraction <= 0.0 {
        return vec![false; n];
    }
    let per = ((STRETCH_M / step).round() as usize).max(1);
    let mut rng = Rng::new(seed ^ 0x5eed_1a5e);
    let chunks: Vec<bool> = (0..n.div_ceil(per))
        .map(|_| rng.uniform() < opts.inside_fraction)
        .collect();
    (0..n).map(|k| chunks[k / per]).collect()
}

/// Per node: whether the driver coasts there — the `coast_nodes` nodes right before each
/// braking zone that is reached at full throttle (at most one corner-limited node between
/// the full throttle and the brakes).
pub fn coast_before_braking(regime: &[Regime], coast_nodes: usize) -> Vec<bool> {
    let n = regime.len();
    let mut coast = vec![false; n];
    if coast_nodes == 0 {
        return coast;
    }
    for k in 2..n {
        let from_full = regime[k - 1] == Regime::Power
            || (regime[k - 1] == Regime::Corner && regime[k - 2] == Regime::Power);
        if regime[k] == Regime::Brake && regime[k - 1] != Regime::Brake && from_full {
            for j in (k.saturating_sub(coast_nodes)..k).rev() {
                if regime[j] == Regime::Brake {
                    break;
                }
                coast[j] = true;
            }
        }
    }
    coast
}

/// The throttle sensor's reading of a true pedal position (noise `normal` × σ).
pub fn throttle_reading(opts: &DriverOptions, throttle: f64, normal: f64) -> f64 {
    let sat = opts.throttle_saturation;
    (throttle.min(sat) + opts.throttle_noise * normal).clamp(0.0, sat)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_share_and_coasting() {
        let o = DriverOptions {
            inside_fraction: 0.2,
            ..DriverOptions::default()
        };
        let inside = inside_stretches(200_000, 1.0, &o, 3);
        let share = inside.iter().filter(|x| **x).count() as f64 / 2e5;
        assert!((share - 0.2).abs() < 0.03, "{share}");
        use Regime::*;
        let r = [
            Power, Power, Power, Corner, Brake, Brake, Corner, Corner, Brake, Power, Brake,
        ];
        let c = coast_before_braking(&r, 2);
        assert_eq!(
            c,
            [false, false, true, true, false, false, false, false, false, true, false]
        );
        let o = DriverOptions {
            throttle_saturation: 0.985,
            throttle_noise: 0.01,
            ..DriverOptions::default()
        };
        assert_eq!(throttle_reading(&o, 1.0, 0.0), 0.985);
        assert_eq!(throttle_reading(&o, 1.0, 2.0), 0.985);
        assert!((throttle_reading(&o, 0.5, -1.0) - 0.49).abs() < 1e-12);
    }
}
