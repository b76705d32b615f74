//! The grip-limited set GL of a lap: the samples where the car was at its grip limit, the
//! envelope fit's input, and the nodes where Problem 3 holds the measured speed. Two rules:
//!
//! - `throttle`, the paper's eq. 64: throttle below a threshold and speed above a floor.
//!   The threshold is a fraction of the full-throttle level calibrated from the data
//!   ([`throttle`]: the top of the lap's throttle distribution, because a pedal sensor
//!   saturates anywhere between 98 and 100 %), not of 1.0.
//! - `combined` (the default): the throttle rule, then transients dropped (samples within
//!   [`GripOptions::transient_s`] of full throttle, where the logged pedal and the car's
//!   acceleration are out of step), then only the samples near the outer boundary of
//!   their speed band's g-g cloud kept ([`boundary`]): lift-and-coast, light braking and
//!   corners driven below the limit are inside that boundary.
//!
//! Also the propulsive acceleration a_p = a_long + F_d(v, γ, θ)/m that places a sample in
//! the g-g plane.

pub mod boundary;
pub mod throttle;

use std::fmt;

use serde::{Deserialize, Serialize};

pub use boundary::BandCount;
pub use throttle::ThrottleCalibration;

use crate::error::{Error, Result};
use crate::vehicle::Vehicle;

/// Which samples count as grip-limited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GripRule {
    /// The paper's rule: throttle below the threshold, speed above the floor.
    Throttle,
    /// The throttle rule, minus transients, minus samples inside their band's boundary.
    Combined,
}

impl fmt::Display for GripRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GripRule::Throttle => "throttle",
            GripRule::Combined => "combined",
        })
    }
}

impl std::str::FromStr for GripRule {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "throttle" => Ok(GripRule::Throttle),
            "combined" => Ok(GripRule::Combined),
            _ => Err(format!(
                "unknown grip-limited rule '{s}' (expected throttle or combined)"
            )),
        }
    }
}

impl GripRule {
    /// The names on the command line and in reports.
    pub const NAMES: [&'static str; 2] = ["throttle", "combined"];
}

/// Settings of the grip-limited classification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GripOptions {
    pub rule: GripRule,
    /// Not at full throttle: throttle < this fraction of the full-throttle level.
    pub throttle_threshold: f64,
    /// The full-throttle level (fraction); `None`: calibrated from the lap's throttle.
    pub full_throttle: Option<f64>,
    /// ... and speed > this floor [m/s].
    pub min_speed_mps: f64,
    /// `combined`: samples this close in time to full throttle are transients [s].
    pub transient_s: f64,
    /// `combined`: width of the speed bands whose g-g clouds are compared [m/s].
    pub band_mps: f64,
    /// `combined`: kept when the sample's normalised radius is at least (1 − margin) of
    /// its band and direction's outer radius.
    pub boundary_margin: f64,
}

impl Default for GripOptions {
    fn default() -> Self {
        GripOptions {
            rule: GripRule::Combined,
            throttle_threshold: 0.97,
            full_throttle: None,
            min_speed_mps: 15.0,
            transient_s: 0.25,
            band_mps: 5.0,
            boundary_margin: 0.15,
        }
    }
}

impl GripOptions {
    fn validate(&self) -> Result<()> {
        let bad = |flag: &str, v: f64, want: &str| {
            Err(Error::Usage(format!("{flag} must be {want}, got {v}")))
        };
        if !(self.throttle_threshold > 0.0 && self.throttle_threshold <= 1.0) {
            return bad("--throttle-threshold", self.throttle_threshold, "in (0, 1]");
        }
        if let Some(f) = self.full_throttle {
            if !(f > 0.0 && f.is_finite()) {
                return bad("--full-throttle", f, "> 0");
            }
        }
        if !(self.min_speed_mps.is_finite() && self.min_speed_mps >= 0.0) {
            return bad("--gl-min-speed", self.min_speed_mps, ">= 0");
        }
        if !(self.transient_s.is_finite() && self.transient_s >= 0.0) {
            return bad("the transient window", self.transient_s, ">= 0 s");
        }
        if !(self.band_mps.is_finite() && self.band_mps > 0.0) {
            return bad("the speed band width", self.band_mps, "> 0 m/s");
        }
        if !(self.boundary_margin > 0.0 && self.boundary_margin < 1.0) {
            return bad("--gl-boundary-margin", self.boundary_margin, "in (0, 1)");
        }

        Ok(())
    }
}

/// The samples of a lap the classification looks at (each slice of one length).
#[derive(Debug, Clone, Copy)]
pub struct GripInput<'a> {
    /// Time [s].
    pub t: &'a [f64],
    pub v: &'a [f64],
    /// Lateral acceleration of the g-g plane [m/s²].
    pub a_lat: &'a [f64],
    /// Propulsive acceleration [m/s²].
    pub a_p: &'a [f64],
    pub throttle: &'a [f64],
}

/// How many samples each rule kept and why the others went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GripReport {
    pub rule: GripRule,
    pub throttle: ThrottleCalibration,
    /// Samples looked at.
    pub samples: usize,
    /// Dropped: at or below the speed floor.
    pub below_speed_floor: usize,
    /// Dropped: at full throttle (throttle ≥ the calibrated limit).
    pub full_throttle: usize,
    /// Kept by the paper's throttle rule.
    pub throttle_rule: usize,
    /// `combined`: dropped as transients (within `transient_s` of full throttle).
    pub transient: usize,
    /// `combined`: dropped inside their band's g-g boundary.
    pub inside_boundary: usize,
    /// Grip-limited samples of the rule used.
    pub kept: usize,
    /// `combined`: the speed bands and what each kept.
    pub bands: Vec<BandCount>,
}

impl GripReport {
    /// The counts in words.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} rule: {} of {} samples grip-limited; full throttle calibrated at {:.4} ({}), limit {:.4}: {} at full throttle, {} at or below {} m/s; throttle rule kept {}",
            self.rule,
            self.kept,
            self.samples,
            self.throttle.full_throttle,
            self.throttle.source,
            self.throttle.limit,
            self.full_throttle,
            self.below_speed_floor,
            self.throttle.min_speed_mps,
            self.throttle_rule
        );
        if self.rule == GripRule::Combined {
            s.push_str(&format!(
                ", of which {} transients (within {} s of full throttle) and {} inside their speed band's g-g boundary were dropped",
                self.transient, self.throttle.transient_s, self.inside_boundary
            ));
        }
        s
    }
}

/// What [`classify`] found.
#[derive(Debug, Clone)]
pub struct GripSelection {
    /// Grip-limited per sample, by the rule asked for.
    pub keep: Vec<bool>,
    /// Not at full throttle and above the speed floor per sample (the paper's rule):
    /// where the driver chose the speed, which Problem 3 holds.
    pub throttle_rule: Vec<bool>,
    pub report: GripReport,
}

/// Classifies the samples of `inp`.
pub fn classify(inp: &GripInput, opts: &GripOptions) -> Result<GripSelection> {
    opts.validate()?;
    let n = inp.t.len();
    let cal = throttle::calibrate(inp.throttle, inp.v, opts);
    // A NaN speed counts as slow, a NaN throttle as full: neither is grip-limited.
    let slow: Vec<bool> = inp
        .v
        .iter()
        .map(|v| v.is_nan() || *v <= opts.min_speed_mps)
        .collect();
    let full: Vec<bool> = inp
        .throttle
        .iter()
        .map(|th| th.is_nan() || *th >= cal.limit)
        .collect();
    let by_throttle: Vec<bool> = (0..n).map(|i| !slow[i] && !full[i]).collect();
    let mut keep = by_throttle.clone();
    let throttle_rule = keep.iter().filter(|k| **k).count();
    let (mut transient, mut inside, mut bands) = (0, 0, Vec::new());
    if opts.rule == GripRule::Combined {
        for (i, near) in throttle::near_full(inp.t, &full, opts.transient_s)
            .into_iter()
            .enumerate()
        {
            if keep[i] && near {
                keep[i] = false;
                transient += 1;
            }
        }
        let before = keep.iter().filter(|k| **k).count();
        bands = boundary::keep_outer(inp, &mut keep, opts);
        inside = before - keep.iter().filter(|k| **k).count();
    }
    let report = GripReport {
        rule: opts.rule,
        samples: n,
        below_speed_floor: slow.iter().filter(|s| **s).count(),
        full_throttle: (0..n).filter(|&i| full[i] && !slow[i]).count(),
        throttle_rule,
        transient,
        inside_boundary: inside,
        kept: keep.iter().filter(|k| **k).count(),
        bands,
        throttle: cal,
    };
    Ok(GripSelection {
        keep,
        throttle_rule: by_throttle,
        report,
    })
}

/// Propulsive acceleration per mass: a_p = a_long + F_d(v, γ, θ)/m.
pub fn propulsive_accel(vehicle: &Vehicle, a_long: f64, v: f64, gamma: f64, slope: f64) -> f64 {
    a_long + vehicle.drag_force(v, gamma, slope) / vehicle.chassis.mass_kg
}
