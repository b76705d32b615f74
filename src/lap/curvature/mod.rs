//! Path curvature γ(s) of a lap from one of four sources — a_lat/v², yaw_rate/v, the
//! x/y path and the GPS course ([`source`]) — smoothed over distance with a periodic Gaussian kernel (the lap
//! is closed) and guarded at low speed, where a_lat/v² and yaw_rate/v are not trusted.
//!
//! A closed lap turns by a whole number of turns (±2π on an ordinary circuit): for every
//! source the lap carries, the report gives the heading change ∫γ ds and how far it is
//! from the nearest whole turn (the closure error). `auto` (the default) uses the source
//! that closes best, a near tie going to the yaw rate (the quietest source), then the
//! x/y path, then a_lat; the GPS course closes by construction and is auto's choice only
//! when it is the lap's one source (`--curvature-source course` asks for it). `fused`
//! combines the x/y path with the yaw rate (else a_lat) ([`fuse`]: the inertial source's scale and offset found against the path, its short
//! wavelengths with the path's long ones); it is not the default because on the fidelity
//! benchmark's simulated laps (an unbiased gyro) and the real RaceCapture lap it was
//! less accurate than the best-closing source.
//! `close_heading` rescales γ so that the lap closes exactly. What was chosen and why is
//! in [`CurvatureReport`]. The curvature and length of closed x/y curves (circuit files)
//! are in [`xy`].

pub mod fuse;
mod source;
pub mod xy;

use std::f64::consts::TAU;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::segment::LapSamples;
use crate::error::{Error, Result};
use crate::ingest::Signal;
pub use xy::{xy_curve, Polyline, XyCurve};

/// Where γ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CurvatureSource {
    /// The available source whose heading closes best over the lap.
    Auto,
    /// γ = a_lat / v².
    ALat,
    /// γ = yaw_rate / v.
    YawRate,
    /// γ from the x/y path.
    Xy,
    /// γ = −dχ/ds, χ the GPS course over ground (clockwise from north).
    Course,
    /// The x/y path's long wavelengths with the yaw rate's (else a_lat's) short ones.
    Fused,
}

impl fmt::Display for CurvatureSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CurvatureSource::Auto => "auto",
            CurvatureSource::ALat => "a-lat",
            CurvatureSource::YawRate => "yaw-rate",
            CurvatureSource::Xy => "xy",
            CurvatureSource::Course => "course",
            CurvatureSource::Fused => "fused",
        })
    }
}

impl std::str::FromStr for CurvatureSource {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(CurvatureSource::Auto),
            "a-lat" => Ok(CurvatureSource::ALat),
            "yaw-rate" => Ok(CurvatureSource::YawRate),
            "xy" => Ok(CurvatureSource::Xy),
            "course" => Ok(CurvatureSource::Course),
            "fused" => Ok(CurvatureSource::Fused),
            _ => Err(format!(
                "unknown curvature source '{s}' (expected auto, a-lat, yaw-rate, xy, course or fused)"
            )),
        }
    }
}

impl CurvatureSource {
    /// The names on the command line and in reports.
    pub const NAMES: [&'static str; 6] = ["auto", "a-lat", "yaw-rate", "xy", "course", "fused"];

    /// The measured sources, in the order `auto` prefers them on a tie: the yaw rate is
    /// the quietest (a gyro integrates to the heading; the path's curvature is a second
    /// derivative of positions), a_lat carries the roll and the bank of the road. The GPS
    /// course, last, is one derivative from γ, but auto takes it only when it is the lap's
    /// one source: it closes the lap by construction, and on the fidelity benchmark's
    /// GPS-only laps (course noise of a real receiver) it was less accurate than the path.
    pub const MEASURED: [CurvatureSource; 4] = [
        CurvatureSource::YawRate,
        CurvatureSource::Xy,
        CurvatureSource::ALat,
        CurvatureSource::Course,
    ];

    /// Default smoothing σ [m]: positions need more than accelerations.
    pub fn default_smoothing_m(self) -> f64 {
        match self {
            CurvatureSource::Xy | CurvatureSource::Fused => 8.0,
            _ => 4.0,
        }
    }
}

/// σ of the light smoothing used to measure the length of an x/y path [m].
pub const XY_LENGTH_SIGMA_M: f64 = 2.0;

/// A chosen source whose heading misses a whole turn by more than this share gets a
/// note (the lap's curvature is then scaled wrong, or a sensor reads wrong).
pub const CLOSURE_NOTE: f64 = 0.03;

/// Closure errors this close count as a tie, broken by [`CurvatureSource::MEASURED`].
const CLOSURE_TIE: f64 = 0.002;

/// Settings of the curvature reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvatureOptions {
    pub source: CurvatureSource,
    /// σ of the Gaussian smoothing kernel [m]; `None`: chosen by cross-validation for a
    /// measured a_lat or yaw rate, else the source's default.
    pub smoothing_m: Option<f64>,
    /// Samples below this speed do not contribute (a_lat and yaw-rate methods) [m/s].
    pub min_speed_mps: f64,
    /// Scale γ so that ∫γ ds over the lap is a whole number of turns exactly.
    pub close_heading: bool,
}

impl Default for CurvatureOptions {
    fn default() -> Self {
        CurvatureOptions {
            source: CurvatureSource::Auto,
            smoothing_m: None,
            min_speed_mps: 10.0,
            close_heading: false,
        }
    }
}

/// How one source's heading closes over the lap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeadingClosure {
    pub source: CurvatureSource,
    /// ∫γ ds over the lap [deg] (−360 for one clockwise turn).
    pub heading_change_deg: f64,
    /// The nearest whole number of turns (±1 on an ordinary circuit, 0 on a figure eight).
    pub turns: i64,
    /// ∫γ ds / (2π·turns) − 1, or ∫γ ds / 2π when `turns` is 0.
    pub closure_error: f64,
}

impl HeadingClosure {
    fn of(source: CurvatureSource, gamma: &[f64], ds: f64) -> HeadingClosure {
        let total: f64 = gamma.iter().sum::<f64>() * ds;
        let turns = (total / TAU).round() as i64;
        let closure_error = if turns == 0 {
            total / TAU
        } else {
            total / (TAU * turns as f64) - 1.0
        };
        HeadingClosure {
            source,
            heading_change_deg: total.to_degrees(),
            turns,
            closure_error,
        }
    }
}

/// What was done, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct CurvatureReport {
    /// The source γ came from (never `auto`).
    pub source: CurvatureSource,
    /// The source asked for (`auto` or the same as `source`).
    pub requested: CurvatureSource,
    pub smoothing_m: f64,
    /// How σ was chosen: as asked, by cross-validation on the source's samples (with its
    /// noise), or the source's default.
    pub smoothing: String,
    pub min_speed_mps: f64,
    /// Samples not used (below the speed floor).
    pub excluded_samples: usize,
    /// RMS of γ on the grid [1/m].
    pub rms_1pm: f64,
    /// Length of the smoothed x/y path (x/y method only) [m].
    pub xy_length_m: Option<f64>,
    /// The heading closure of every source the lap carries.
    pub closures: Vec<HeadingClosure>,
    /// The factor γ was scaled by so that the lap closes (1 without `close_heading`).
    pub heading_scale: f64,
    /// Why this source, in words.
    pub choice: String,
    /// What the user should know (a heading that does not close, sources that turn
    /// opposite ways).
    pub notes: Vec<String>,
    /// The fusion's estimates, when γ is fused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fusion: Option<fuse::FusionReport>,
}

impl CurvatureReport {
    /// The closure of the source used.
    pub fn chosen_closure(&self) -> Option<&HeadingClosure> {
        self.closures.iter().find(|c| c.source == self.source)
    }

    /// Sources that turn the lap opposite ways (e.g. a_lat against the yaw rate): a sign
    /// convention is broken in the map. The message lists their heading changes.
    pub fn sign_conflict(&self) -> Option<String> {
        let turning: Vec<&HeadingClosure> = self.closures.iter().filter(|c| c.turns != 0).collect();
        let pos = turning.iter().any(|c| c.turns > 0);
        let neg = turning.iter().any(|c| c.turns < 0);
        (pos && neg).then(|| {
            let list: Vec<String> = turning
                .iter()
                .map(|c| format!("{} {:+.0}°", c.source, c.heading_change_deg))
                .collect();
            format!(
                "the curvature sources turn the lap opposite ways ({}): a sign is flipped in the map",
                list.join(", ")
            )
        })
    }
}

/// γ at the grid positions `grid_s` (spacing `ds`) of a lap, from the source `opts` asks
/// for (or the best-closing one), and the report.
pub fn lap_curvature(
    lap: &LapSamples,
    grid_s: &[f64],
    ds: f64,
    opts: &CurvatureOptions,
    path: &std::path::Path,
) -> Result<(Vec<f64>, CurvatureReport)> {
    if let Some(h) = opts.smoothing_m {
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::Usage(format!(
                "curvature smoothing must be > 0 m, got {h}"
            )));
        }
    }
    // σ per source: as asked, else cross-validated on the inertial sources' own samples,
    // else the source's default.
    let chosen_sigma: Vec<(CurvatureSource, f64, String)> = CurvatureSource::MEASURED
        .into_iter()
        .map(|s| match opts.smoothing_m {
            Some(h) => (s, h, format!("σ = {h} m as asked")),
            None => match source::cv_sigma(lap, s, opts.min_speed_mps) {
                Some((h, why)) => (s, h, why),
                None => (
                    s,
                    s.default_smoothing_m(),
                    format!("σ = {} m, the {s} default", s.default_smoothing_m()),
                ),
            },
        })
        .collect();
    let sigma = |s: CurvatureSource| {
        chosen_sigma
            .iter()
            .find(|c| c.0 == s)
            .map_or(s.default_smoothing_m(), |c| c.1)
    };
    let smoothing_of = |s: CurvatureSource| {
        chosen_sigma
            .iter()
            .find(|c| c.0 == s)
            .map_or_else(String::new, |c| c.2.clone())
    };
    // Every source the lap carries (the one asked for must be among them).
    let mut candidates = Vec::new();
    for s in CurvatureSource::MEASURED {
        let g = || {
            source::gamma(lap, grid_s, s, sigma(s), opts.min_speed_mps, path).map(|mut c| {
                c.smoothing = smoothing_of(s);
                c
            })
        };
        if opts.source == s {
            // The source asked for fails here, naming its missing signal.
            candidates.push(g()?);
        } else if source::available(lap, s) {
            // Another source only adds to the comparison when it has usable samples.
            if let Ok(c) = g() {
                candidates.push(c);
            }
        }
    }
    if candidates.is_empty() {
        return Err(Error::input(
            path,
            "accel_lat",
            "no curvature source: the lap has neither accel_lat, yaw_rate, x/y nor a course",
        ));
    }
    let mut closures: Vec<HeadingClosure> = candidates
        .iter()
        .map(|c| HeadingClosure::of(c.source, &c.gamma, ds))
        .collect();
    // The fusion, when the lap has the path and an inertial source.
    let mut fusion_notes = Vec::new();
    if opts.source == CurvatureSource::Fused {
        let xy = candidates.iter().find(|c| c.source == CurvatureSource::Xy);
        let ws: Vec<(CurvatureSource, Vec<f64>)> =
            [CurvatureSource::YawRate, CurvatureSource::ALat]
                .into_iter()
                .filter(|s| candidates.iter().any(|c| c.source == *s))
                // a_lat derived from the path (or computed by the logger from its GPS) is
                // the path again, not a second sensor.
                .filter(|s| !from_gps(lap, *s))
                .map(|s| {
                    let pow = if s == CurvatureSource::YawRate { 1 } else { 2 };
                    (
                        s,
                        source::inverse_speed(lap, grid_s, pow, sigma(s), opts.min_speed_mps),
                    )
                })
                .collect();
        let inertial: Vec<fuse::Inertial<'_>> = ws
            .iter()
            .filter_map(|(s, w)| {
                candidates
                    .iter()
                    .find(|c| c.source == *s)
                    .map(|c| fuse::Inertial {
                        source: *s,
                        gamma: &c.gamma,
                        w,
                    })
            })
            .collect();
        let fused = match xy {
            Some(xy) if !inertial.is_empty() => {
                let (f, out) = fuse::fuse(grid_s, lap.length_m, &xy.gamma, &inertial);
                fusion_notes = out;
                f
            }
            _ => None,
        };
        match fused {
            Some((gamma, report)) => {
                let closure = HeadingClosure::of(CurvatureSource::Fused, &gamma, ds);
                let unit = if report.inertial == CurvatureSource::YawRate {
                    "rad/s"
                } else {
                    "m/s²"
                };
                let choice = format!(
                    "{}: fused: the x/y path's heading at wavelengths over 2π·{:.0} m, {} for the corners (its scale {:.3} and offset {:+.4} {unit} found against the path, correlation {:.3}); closes {:+.2} % of {} turn(s)",
                    "fused as asked",
                    report.crossover_m,
                    report.inertial,
                    report.scale,
                    report.offset,
                    report.correlation,
                    100.0 * closure.closure_error,
                    closure.turns
                );
                closures.push(closure);
                candidates.push(source::SourceGamma {
                    source: CurvatureSource::Fused,
                    gamma,
                    smoothing_m: sigma(CurvatureSource::Fused),
                    smoothing: format!(
                        "σ = {} m on the path; {}",
                        sigma(CurvatureSource::Fused),
                        smoothing_of(report.inertial)
                    ),
                    excluded: candidates
                        .iter()
                        .find(|c| c.source == report.inertial)
                        .map_or(0, |c| c.excluded),
                    xy_length_m: xy.and_then(|c| c.xy_length_m),
                });
                // The fused source was pushed last.
                let last = candidates.len() - 1;
                return finish(
                    candidates,
                    closures,
                    last,
                    choice,
                    fusion_notes,
                    Some(report),
                    opts,
                );
            }
            None if opts.source == CurvatureSource::Fused => {
                let why = if xy.is_none() {
                    "the lap has no x/y path".to_string()
                } else if inertial.is_empty() {
                    let gps: Vec<String> = [CurvatureSource::YawRate, CurvatureSource::ALat]
                        .into_iter()
                        .filter(|s| candidates.iter().any(|c| c.source == *s))
                        .map(|s| s.to_string())
                        .collect();
                    if gps.is_empty() {
                        "the lap has neither yaw_rate nor accel_lat".to_string()
                    } else {
                        format!(
                            "the lap's {} {} the GPS's (derived from its course or path, or computed by the logger from it), not a sensor of its own to fuse with the path",
                            gps.join(" and "),
                            if gps.len() == 1 { "is" } else { "are" }
                        )
                    }
                } else {
                    fusion_notes.join("; ")
                };
                return Err(Error::input(
                    path,
                    "curvature",
                    format!("--curvature-source fused needs the x/y path and a yaw rate or a_lat that follows it: {why}"),
                ));
            }
            None => {}
        }
    }
    let mut slow_note = None;
    let (pick, choice) = if opts.source == CurvatureSource::Auto {
        // The course closes the lap by construction (its γ integrates to the course's own
        // change over the lap), so its closure says nothing of its noise: auto compares
        // the others, and takes the course only when it is the lap's one source.
        let eligible: Vec<usize> = (0..closures.len())
            .filter(|&i| closures[i].source != CurvatureSource::Course)
            .collect();
        let eligible: Vec<usize> = if eligible.is_empty() {
            (0..closures.len()).collect()
        } else {
            eligible
        };
        // A GPS too slow to resolve the corners: its sources are left out while a
        // sensor of its own (a gyro, an accelerometer) remains.
        let eligible = match lap.slow_gps() {
            Some(g) => {
                let (gps, sensors): (Vec<usize>, Vec<usize>) = eligible
                    .iter()
                    .partition(|&&i| from_gps(lap, closures[i].source));
                if !gps.is_empty() && !sensors.is_empty() {
                    let names: Vec<String> = gps
                        .iter()
                        .map(|&i| closures[i].source.to_string())
                        .collect();
                    slow_note = Some(format!(
                        "curvature: {} left out: the GPS updates at {}, too slowly to resolve the corners",
                        names.join(" and "),
                        g.describe()
                    ));
                    sensors
                } else {
                    eligible
                }
            }
            None => eligible,
        };
        let best = eligible
            .iter()
            .copied()
            .min_by(|&a, &b| {
                closures[a]
                    .closure_error
                    .abs()
                    .total_cmp(&closures[b].closure_error.abs())
            })
            .unwrap_or(0);
        // A near tie goes to the first in preference order (yaw rate, x/y, a_lat).
        let e = closures[best].closure_error.abs();
        let pick = eligible
            .iter()
            .copied()
            .find(|&i| closures[i].closure_error.abs() <= e + CLOSURE_TIE)
            .unwrap_or(best);
        let others: Vec<String> = closures
            .iter()
            .filter(|c| c.source != closures[pick].source)
            .map(|c| format!("{} {:+.1} %", c.source, 100.0 * c.closure_error))
            .collect();
        let why = format!(
            "auto: {} closes best{} ({:+.1} % of {} turn(s){})",
            closures[pick].source,
            if slow_note.is_some() {
                " of the sources the slow GPS leaves"
            } else {
                ""
            },
            100.0 * closures[pick].closure_error,
            closures[pick].turns,
            if others.is_empty() {
                ", the only source".to_string()
            } else {
                format!("; {}", others.join(", "))
            }
        );
        (pick, why)
    } else {
        let pick = closures
            .iter()
            .position(|c| c.source == opts.source)
            .unwrap_or(0);
        (pick, format!("{} as asked", opts.source))
    };
    let (gamma, mut report) = finish(candidates, closures, pick, choice, fusion_notes, None, opts)?;
    report.notes.extend(slow_note);
    Ok((gamma, report))
}

/// Whether curvature `source` comes from the lap's GPS: the path, the course, or an a_lat
/// (or yaw rate) derived from the path or computed by the logger from its GPS. A fused γ
/// is the path's, with the corners of its inertial source.
pub fn from_gps(lap: &LapSamples, source: CurvatureSource) -> bool {
    match source {
        CurvatureSource::Xy | CurvatureSource::Course => true,
        CurvatureSource::ALat => lap.gps_based(Signal::AccelLat),
        CurvatureSource::YawRate => lap.gps_based(Signal::YawRate),
        CurvatureSource::Fused | CurvatureSource::Auto => false,
    }
}

/// The chosen source's γ (closed if asked) and the report.
fn finish(
    mut candidates: Vec<source::SourceGamma>,
    closures: Vec<HeadingClosure>,
    pick: usize,
    choice: String,
    fusion_notes: Vec<String>,
    fusion: Option<fuse::FusionReport>,
    opts: &CurvatureOptions,
) -> Result<(Vec<f64>, CurvatureReport)> {
    let chosen = candidates.swap_remove(pick);
    let closure = &closures[pick];
    let mut gamma = chosen.gamma;
    let mut notes: Vec<String> = fusion_notes
        .into_iter()
        .map(|n| format!("curvature fusion left out {n}"))
        .collect();
    let mut heading_scale = 1.0;
    if opts.close_heading {
        if closure.turns == 0 {
            notes.push(format!(
                "--close-heading: {} turns the lap by {:+.1}°, no whole turn to close onto; γ left unscaled",
                closure.source, closure.heading_change_deg
            ));
        } else {
            heading_scale = 1.0 / (1.0 + closure.closure_error);
            for g in gamma.iter_mut() {
                *g *= heading_scale;
            }
        }
    } else if closure.closure_error.abs() > CLOSURE_NOTE {
        notes.push(format!(
            "the heading from {} misses {} whole turn(s) by {:+.1} % ({:+.1}°): the curvature and the lap's lateral accelerations are scaled that much off (pass --close-heading to rescale γ, or use another --curvature-source)",
            closure.source,
            closure.turns,
            100.0 * closure.closure_error,
            closure.heading_change_deg
        ));
    }
    let rms = (gamma.iter().map(|g| g * g).sum::<f64>() / gamma.len().max(1) as f64).sqrt();
    let mut report = CurvatureReport {
        source: chosen.source,
        requested: opts.source,
        smoothing_m: chosen.smoothing_m,
        smoothing: chosen.smoothing,
        min_speed_mps: opts.min_speed_mps,
        excluded_samples: chosen.excluded,
        rms_1pm: rms,
        xy_length_m: chosen.xy_length_m,
        closures,
        heading_scale,
        choice,
        notes,
        fusion,
    };
    if let Some(conflict) = report.sign_conflict() {
        report.notes.push(conflict);
    }
    Ok((gamma, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_of_one_clockwise_turn_and_of_a_figure_eight() {
        let n = 1000;
        let ds = 2.0;
        // One clockwise turn, 2 % short.
        let g = vec![-0.98 * TAU / (n as f64 * ds); n];
        let c = HeadingClosure::of(CurvatureSource::YawRate, &g, ds);
        assert_eq!(c.turns, -1);
        assert!(
            (c.closure_error + 0.02).abs() < 1e-12,
            "{}",
            c.closure_error
        );
        assert!((c.heading_change_deg + 0.98 * 360.0).abs() < 1e-9);
        // A figure eight: one turn each way, 5° left over.
        let mut g = vec![TAU / (500.0 * ds); 500];
        g.extend(vec![-TAU / (500.0 * ds); 500]);
        g[0] += 5f64.to_radians() / ds;
        let c = HeadingClosure::of(CurvatureSource::Xy, &g, ds);
        assert_eq!(c.turns, 0);
        assert!((c.closure_error - 5.0 / 360.0).abs() < 1e-12);
    }

    #[test]
    fn sources_turning_opposite_ways_are_a_sign_conflict() {
        let c = |source, deg: f64| HeadingClosure {
            source,
            heading_change_deg: deg,
            turns: (deg / 360.0).round() as i64,
            closure_error: 0.0,
        };
        let mut r = CurvatureReport {
            source: CurvatureSource::YawRate,
            requested: CurvatureSource::Auto,
            smoothing_m: 4.0,
            smoothing: String::new(),
            min_speed_mps: 10.0,
            excluded_samples: 0,
            rms_1pm: 0.01,
            xy_length_m: None,
            closures: vec![
                c(CurvatureSource::YawRate, -362.0),
                c(CurvatureSource::ALat, -300.0),
            ],
            heading_scale: 1.0,
            choice: String::new(),
            notes: vec![],
            fusion: None,
        };
        assert_eq!(r.sign_conflict(), None);
        r.closures[1] = c(CurvatureSource::ALat, 300.0);
        let m = r.sign_conflict().unwrap();
        assert!(
            m.contains("yaw-rate -362°") && m.contains("a-lat +300°"),
            "{m}"
        );
    }

    #[test]
    fn names_round_trip() {
        for name in CurvatureSource::NAMES {
            let s: CurvatureSource = name.parse().unwrap();
            assert_eq!(s.to_string(), name);
        }
        assert!("yaw".parse::<CurvatureSource>().is_err());
    }

    /// A circle of 100 m driven at 30 m/s, sampled at 20 Hz: the x/y path closes it, the
    /// accelerometer's a_lat reads 4 % high.
    fn circle(gps: Option<crate::ingest::GpsRate>, a_lat_derived: bool) -> LapSamples {
        let (r, v, rate) = (100.0, 30.0, 20.0);
        let len = TAU * r;
        let n = (len / v * rate) as usize + 1;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
        let s: Vec<f64> = t.iter().map(|t| v * t).collect();
        let mut cols = std::collections::BTreeMap::new();
        cols.insert(Signal::Speed, vec![v; n]);
        cols.insert(Signal::X, s.iter().map(|s| r * (s / r).sin()).collect());
        cols.insert(
            Signal::Y,
            s.iter().map(|s| r * (1.0 - (s / r).cos())).collect(),
        );
        cols.insert(Signal::AccelLat, vec![1.04 * v * v / r; n]);
        LapSamples {
            length_m: len,
            clock_time_s: len / v,
            s,
            t,
            t0_ns: 0,
            cols,
            derived: if a_lat_derived {
                vec![Signal::AccelLat]
            } else {
                Vec::new()
            },
            from_gps: Vec::new(),
            gps,
        }
    }

    #[test]
    fn a_slow_gps_is_left_out_of_the_choice_while_a_sensor_remains() {
        let slow = Some(crate::ingest::GpsRate {
            hz: 1.0,
            declared: true,
        });
        let choose = |lap: &LapSamples| {
            let ds = 2.0;
            let grid: Vec<f64> = (0..(lap.length_m / ds) as usize)
                .map(|i| i as f64 * ds)
                .collect();
            lap_curvature(
                lap,
                &grid,
                ds,
                &CurvatureOptions::default(),
                std::path::Path::new("circle"),
            )
            .unwrap()
            .1
        };
        // A GPS fast enough: the path closes best.
        let r = choose(&circle(None, false));
        assert_eq!(r.source, CurvatureSource::Xy, "{}", r.choice);
        // At one fix a second the accelerometer is used, and the report says why.
        let r = choose(&circle(slow, false));
        assert_eq!(r.source, CurvatureSource::ALat, "{}", r.choice);
        assert!(
            r.choice
                .starts_with("auto: a-lat closes best of the sources the slow GPS leaves (+3.9 %"),
            "{}",
            r.choice
        );
        assert!(
            r.notes.iter().any(|n| n
                == "curvature: xy left out: the GPS updates at 1.00 Hz (as the logger states it), too slowly to resolve the corners"),
            "{:?}",
            r.notes
        );
        // An a_lat derived from that same path is no sensor: the choice is as before.
        let r = choose(&circle(slow, true));
        assert_eq!(r.source, CurvatureSource::Xy, "{}", r.choice);
        assert!(
            r.notes.iter().all(|n| !n.contains("left out")),
            "{:?}",
            r.notes
        );
    }
}
