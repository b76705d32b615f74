//! The longitudinal acceleration a lap's g-g plane and the car identification use: the
//! logged accelerometer, or the time derivative of the logged speed. A longitudinal
//! accelerometer can drift from the car's real acceleration with speed (pitch under aero
//! load, a loose or tilted mount — the real MoTeC `Sample1.ld` reads 4 m/s² high at
//! 65 m/s, so braking from top speed looks like 0.2 g), while dv/dt of a wheel or ground
//! speed sensor does not. `auto` compares the two per speed band and keeps the
//! accelerometer unless they disagree there by more than [`BIAS_LIMIT_MPS2`]
//! (a 5 % grade shifts the accelerometer by only 0.5 m/s²).

use std::fmt;

use serde::{Deserialize, Serialize};

use super::segment::LapSamples;
use crate::ingest::Signal;
use crate::numeric::stats::window_slope;

/// Where the longitudinal acceleration comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccelLongSource {
    /// The accelerometer unless it disagrees with dv/dt in a speed band.
    Auto,
    /// The logged longitudinal accelerometer.
    Accelerometer,
    /// dv/dt of the logged speed.
    Speed,
}

impl fmt::Display for AccelLongSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            AccelLongSource::Auto => "auto",
            AccelLongSource::Accelerometer => "accelerometer",
            AccelLongSource::Speed => "speed",
        })
    }
}

impl std::str::FromStr for AccelLongSource {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(AccelLongSource::Auto),
            "accelerometer" => Ok(AccelLongSource::Accelerometer),
            "speed" => Ok(AccelLongSource::Speed),
            _ => Err(format!(
                "unknown longitudinal acceleration source '{s}' (expected auto, accelerometer or speed)"
            )),
        }
    }
}

impl AccelLongSource {
    /// The names on the command line and in reports.
    pub const NAMES: [&'static str; 3] = ["auto", "accelerometer", "speed"];
}

/// Half width of the window of the speed's least-squares slope [s].
pub const SLOPE_HALF_WIDTH_S: f64 = 0.25;
/// Width of the speed bands of the comparison [m/s].
pub const BAND_MPS: f64 = 10.0;
/// Fewest samples that make a band count.
pub const MIN_BAND_SAMPLES: usize = 50;
/// Mean accelerometer − dv/dt in a band beyond which `auto` uses dv/dt [m/s²].
pub const BIAS_LIMIT_MPS2: f64 = 1.0;
/// Samples slower than this are not compared [m/s].
const MOVING_MPS: f64 = 10.0;

/// The accelerometer against dv/dt in one speed band.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandBias {
    pub v_lo_mps: f64,
    pub v_hi_mps: f64,
    pub samples: usize,
    /// Mean of accelerometer − dv/dt [m/s²].
    pub mean_bias_mps2: f64,
}

/// Which longitudinal acceleration was used, and the comparison behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccelLongReport {
    /// The source asked for.
    pub requested: AccelLongSource,
    /// The source used (never `auto`).
    pub source: AccelLongSource,
    /// Accelerometer − dv/dt per speed band with enough samples.
    pub bands: Vec<BandBias>,
    /// Why, in words.
    pub choice: String,
}

/// The longitudinal acceleration at every sample of `lap` [m/s²] and the report.
/// Without an accelerometer (or with a lap too short to differentiate) the
/// accelerometer column is returned as is.
pub fn longitudinal(lap: &LapSamples, requested: AccelLongSource) -> (Vec<f64>, AccelLongReport) {
    let acc = lap.col(Signal::AccelLong).unwrap_or(&[]).to_vec();
    let v = lap.col(Signal::Speed).unwrap_or(&[]);
    let dvdt = window_slope(&lap.t, v, SLOPE_HALF_WIDTH_S);
    let nb = (v.iter().cloned().fold(0.0, f64::max) / BAND_MPS).ceil() as usize;
    let mut sums = vec![(0usize, 0.0f64); nb.max(1)];
    for i in 0..acc.len().min(dvdt.len()) {
        if v[i] > MOVING_MPS && dvdt[i].is_finite() && acc[i].is_finite() {
            let b = ((v[i] / BAND_MPS) as usize).min(sums.len() - 1);
            sums[b].0 += 1;
            sums[b].1 += acc[i] - dvdt[i];
        }
    }
    let bands: Vec<BandBias> = sums
        .iter()
        .enumerate()
        .filter(|(_, (n, _))| *n >= MIN_BAND_SAMPLES)
        .map(|(b, (n, s))| BandBias {
            v_lo_mps: b as f64 * BAND_MPS,
            v_hi_mps: (b + 1) as f64 * BAND_MPS,
            samples: *n,
            mean_bias_mps2: s / *n as f64,
        })
        .collect();
    let worst = bands
        .iter()
        .max_by(|a, b| a.mean_bias_mps2.abs().total_cmp(&b.mean_bias_mps2.abs()));
    let differentiable = dvdt.iter().any(|d| d.is_finite());
    let (source, choice) = match requested {
        AccelLongSource::Accelerometer => (requested, "accelerometer as asked".to_string()),
        AccelLongSource::Speed if differentiable => (requested, "dv/dt as asked".to_string()),
        AccelLongSource::Speed => (
            AccelLongSource::Accelerometer,
            "dv/dt asked for, but the lap is too short to differentiate: accelerometer".into(),
        ),
        AccelLongSource::Auto => match worst {
            Some(w) if w.mean_bias_mps2.abs() > BIAS_LIMIT_MPS2 && differentiable => (
                AccelLongSource::Speed,
                format!(
                    "auto: the accelerometer reads {:+.2} m/s² against dv/dt of the speed at {:.0}–{:.0} m/s ({} samples; limit ±{BIAS_LIMIT_MPS2} m/s²): dv/dt used",
                    w.mean_bias_mps2, w.v_lo_mps, w.v_hi_mps, w.samples
                ),
            ),
            Some(w) => (
                AccelLongSource::Accelerometer,
                format!(
                    "auto: the accelerometer agrees with dv/dt of the speed within {:.2} m/s² in every speed band",
                    w.mean_bias_mps2.abs()
                ),
            ),
            None => (
                AccelLongSource::Accelerometer,
                "auto: no speed band with enough samples to compare: accelerometer".into(),
            ),
        },
    };
    let a = match source {
        AccelLongSource::Speed => dvdt
            .iter()
            .zip(&acc)
            .map(|(d, a)| if d.is_finite() { *d } else { *a })
            .collect(),
        _ => acc,
    };
    (
        a,
        AccelLongReport {
            requested,
            source,
            bands,
            choice,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A lap accelerating from 15 to 65 m/s at 1 m/s² (20 Hz), its accelerometer reading
    /// `bias(v)` high.
    fn lap(bias: impl Fn(f64) -> f64) -> LapSamples {
        let dt = 0.05;
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * dt).collect();
        let v: Vec<f64> = t.iter().map(|t| 15.0 + t).collect();
        let a: Vec<f64> = v.iter().map(|v| 1.0 + bias(*v)).collect();
        let mut s = vec![0.0];
        for i in 1..t.len() {
            s.push(s[i - 1] + 0.5 * (v[i] + v[i - 1]) * dt);
        }
        let mut cols = BTreeMap::new();
        cols.insert(Signal::Speed, v);
        cols.insert(Signal::AccelLong, a);
        LapSamples {
            length_m: *s.last().unwrap(),
            s,
            clock_time_s: 50.0,
            t,
            t0_ns: 0,
            cols,
            derived: Vec::new(),
            from_gps: Vec::new(),
            gps: None,
        }
    }

    #[test]
    fn auto_keeps_a_good_accelerometer_and_replaces_one_that_drifts_with_speed() {
        let (a, r) = longitudinal(&lap(|_| 0.0), AccelLongSource::Auto);
        assert_eq!(r.source, AccelLongSource::Accelerometer, "{}", r.choice);
        assert!(r.bands.iter().all(|b| b.mean_bias_mps2.abs() < 1e-6));
        assert_eq!(a[500], 1.0);
        let (a, r) = longitudinal(
            &lap(|v| if v > 55.0 { 3.0 } else { 0.0 }),
            AccelLongSource::Auto,
        );
        assert_eq!(r.source, AccelLongSource::Speed, "{}", r.choice);
        assert!(r.choice.contains("60–70 m/s"), "{}", r.choice);
        // dv/dt of the speed is the true 1 m/s² where the accelerometer reads 4.
        assert!((a[900] - 1.0).abs() < 1e-9, "{}", a[900]);
        let (_, r) = longitudinal(
            &lap(|v| if v > 55.0 { 3.0 } else { 0.0 }),
            AccelLongSource::Accelerometer,
        );
        assert_eq!(r.source, AccelLongSource::Accelerometer);
    }
}
