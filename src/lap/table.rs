//! The distance-domain lap table: one lap's samples resampled on the Δs grid of DESIGN.md
//! (s_m, t_s, v_mps, a_long_mps2, a_lat_mps2, a_p_mps2, gamma_1pm, throttle, grip_limited,
//! and the optional signals), its lap length, clock and Euler lap times, the grip-limited
//! samples at full rate for the envelope fit, and export to Parquet or CSV with polars.
//!
//! The g-g plane of the grip-limited samples uses the accelerations the optimal-control
//! problems use: a_p from the longitudinal acceleration [`super::accel`] chose, and
//! a_lat = v²·γ of the curvature source used — the accelerometer's own a_lat when that
//! source is a_lat and γ was not rescaled (then the two are the same signal, unsmoothed).
//! A node is grip-limited (Problem 3 holds its measured speed) when most of the samples
//! within Δs/2 of it are off full throttle by the paper's rule (the nearest sample
//! decides where none is that close): the driver chose the speed there, whether at the
//! limit or not — the combined rule's narrower set is for the envelope fit.

use std::path::Path;

use polars::prelude::*;
use serde::Serialize;

use super::accel::{longitudinal, AccelLongReport, AccelLongSource};
use super::curvature::{lap_curvature, CurvatureOptions, CurvatureReport, CurvatureSource};
use super::grip::{classify, propulsive_accel, GripInput, GripOptions, GripReport};
use super::profile::{check_ds, grid, GridProfile};
use super::segment::LapSamples;
use crate::atomic::{stage, Staged};
use crate::envelope::GlPoint;
use crate::error::{Error, Result};
use crate::ingest::Signal;
use crate::numeric::interp;
use crate::vehicle::Vehicle;

/// Settings of the distance-domain reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableOptions {
    /// Nominal grid spacing Δs [m].
    pub ds: f64,
    pub curvature: CurvatureOptions,
    pub grip: GripOptions,
    /// Where the longitudinal acceleration of the g-g plane comes from.
    pub accel_long: AccelLongSource,
}

impl Default for TableOptions {
    fn default() -> Self {
        TableOptions {
            ds: 5.0,
            curvature: CurvatureOptions::default(),
            grip: GripOptions::default(),
            accel_long: AccelLongSource::Auto,
        }
    }
}

/// Per node: whether most samples within Δs/2 of it are flagged (the nearest sample
/// decides where none is that close). `s` sorted, within [0, lap length).
fn node_flags(s: &[f64], flags: &[bool], grid_s: &[f64], ds: f64) -> Vec<bool> {
    grid_s
        .iter()
        .map(|&q| {
            let lo = s.partition_point(|x| *x < q - 0.5 * ds);
            let hi = s.partition_point(|x| *x < q + 0.5 * ds);
            if hi > lo {
                let yes = flags[lo..hi].iter().filter(|f| **f).count();
                2 * yes > hi - lo
            } else {
                let j = s.partition_point(|x| *x < q);
                let near = match (j.checked_sub(1), s.get(j)) {
                    (Some(a), Some(b)) if q - s[a] <= b - q => a,
                    (Some(a), None) => a,
                    _ => j.min(s.len().saturating_sub(1)),
                };
                flags.get(near).copied().unwrap_or(false)
            }
        })
        .collect()
}

/// One lap on the distance grid.
#[derive(Debug, Clone, Serialize)]
pub struct LapTable {
    /// Δs_eff [m].
    pub ds: f64,
    pub lap_length_m: f64,
    /// Clock time of the lap [s].
    pub clock_time_s: f64,
    /// Σ Δs_eff / v_k on the grid: the lap time compared with optimal laps [s].
    pub euler_time_s: f64,
    /// Log time of the lap's start [ns].
    pub t0_ns: u64,
    pub s_m: Vec<f64>,
    pub t_s: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub a_long_mps2: Vec<f64>,
    pub a_lat_mps2: Vec<f64>,
    pub a_p_mps2: Vec<f64>,
    pub gamma_1pm: Vec<f64>,
    pub throttle: Vec<f64>,
    /// Off full throttle by the paper's rule (the nodes Problem 3 bounds).
    pub grip_limited: Vec<bool>,
    pub slope_rad: Vec<f64>,
    pub brake: Option<Vec<f64>>,
    pub yaw_rate_radps: Option<Vec<f64>>,
    pub x_m: Option<Vec<f64>>,
    pub y_m: Option<Vec<f64>>,
    pub curvature: CurvatureReport,
    /// Which longitudinal acceleration places the samples in the g-g plane.
    pub accel_long: AccelLongReport,
    /// What the lateral axis of the g-g plane is, in words.
    pub gl_lateral: String,
    /// How the grip-limited samples were chosen.
    pub grip: GripReport,
    /// Grip-limited samples at the logged rate (the envelope fit's input).
    #[serde(skip)]
    pub gl_samples: Vec<GlPoint>,
}

impl LapTable {
    /// Resamples a lap on the grid and derives γ, a_p and the grip-limited set.
    pub fn build(
        lap: &LapSamples,
        vehicle: &Vehicle,
        opts: &TableOptions,
        path: &Path,
    ) -> Result<LapTable> {
        check_ds(opts.ds)?;
        if lap.length_m < 3.0 * opts.ds {
            return Err(Error::input(
                path,
                "lap",
                format!(
                    "lap is {:.1} m long, shorter than three grid steps of {} m",
                    lap.length_m, opts.ds
                ),
            ));
        }
        let (n, ds) = grid(lap.length_m, opts.ds);
        let s_m: Vec<f64> = (0..n).map(|k| k as f64 * ds).collect();
        let (gamma, report) = lap_curvature(lap, &s_m, ds, &opts.curvature, path)?;
        let at = |sig: Signal| lap.col(sig).map(|c| lap.at_s(c, &s_m));
        let v = at(Signal::Speed).unwrap_or_default();
        if let Some(k) = v.iter().position(|v| v.is_nan() || *v <= 0.0) {
            return Err(Error::input(
                path,
                "speed",
                format!(
                    "speed is {} m/s at s = {:.1} m of the lap; a lap needs v > 0 everywhere",
                    v[k], s_m[k]
                ),
            ));
        }
        let (long, accel_long) = longitudinal(lap, opts.accel_long);
        let a_long = at(Signal::AccelLong).unwrap_or_default();
        let a_long_gg = lap.at_s(&long, &s_m);
        let a_lat = at(Signal::AccelLat).unwrap_or_default();
        let throttle = at(Signal::Throttle).unwrap_or_default();
        let slope = at(Signal::Slope).unwrap_or_else(|| vec![0.0; n]);
        let t_s = lap.at_s(&lap.t, &s_m);
        let a_p: Vec<f64> = (0..n)
            .map(|k| propulsive_accel(vehicle, a_long_gg[k], v[k], gamma[k], slope[k]))
            .collect();
        let euler_time_s = v.iter().map(|v| ds / v).sum();

        // The samples at the logged rate (without the closing sample) in the g-g plane.
        let m = lap.s.len().saturating_sub(1);
        let gamma_at_samples: Vec<f64> = lap.s[..m]
            .iter()
            .map(|&q| interp::periodic(&s_m, &gamma, lap.length_m, q))
            .collect();
        let col = |sig: Signal| lap.col(sig).unwrap_or(&[]);
        let (sv, sat, sth) = (
            col(Signal::Speed),
            col(Signal::AccelLat),
            col(Signal::Throttle),
        );
        let ssl = lap.col(Signal::Slope);
        let measured_lateral =
            report.source == CurvatureSource::ALat && report.heading_scale == 1.0;
        let gl_lateral = if measured_lateral {
            "a_lat as measured (the curvature source)".to_string()
        } else {
            format!(
                "v²·γ from {}{}",
                report.source,
                if report.heading_scale != 1.0 {
                    format!(" rescaled by {:.4} to close the lap", report.heading_scale)
                } else {
                    String::new()
                }
            )
        };
        let g_lat: Vec<f64> = (0..m)
            .map(|i| {
                if measured_lateral {
                    sat[i]
                } else {
                    sv[i] * sv[i] * gamma_at_samples[i]
                }
            })
            .collect();
        let g_p: Vec<f64> = (0..m)
            .map(|i| {
                propulsive_accel(
                    vehicle,
                    long[i],
                    sv[i],
                    gamma_at_samples[i],
                    ssl.map_or(0.0, |s| s[i]),
                )
            })
            .collect();
        let sel = classify(
            &GripInput {
                t: &lap.t[..m],
                v: &sv[..m],
                a_lat: &g_lat,
                a_p: &g_p,
                throttle: &sth[..m],
            },
            &opts.grip,
        )?;
        let gl_samples = (0..m)
            .filter(|&i| sel.keep[i])
            .map(|i| GlPoint {
                v: sv[i],
                a_lat: g_lat[i],
                a_p: g_p[i],
            })
            .collect();
        // Problem 3 holds the measured speed where the driver chose it: off full throttle.
        let grip_limited = node_flags(&lap.s[..m], &sel.throttle_rule, &s_m, ds);
        let grip = sel.report;

        let (brake, yaw_rate_radps, x_m, y_m) = (
            at(Signal::Brake),
            at(Signal::YawRate),
            at(Signal::X),
            at(Signal::Y),
        );
        Ok(LapTable {
            ds,
            lap_length_m: lap.length_m,
            clock_time_s: lap.clock_time_s,
            euler_time_s,
            t0_ns: lap.t0_ns,
            s_m,
            t_s,
            v_mps: v,
            a_long_mps2: a_long,
            a_lat_mps2: a_lat,
            a_p_mps2: a_p,
            gamma_1pm: gamma,
            throttle,
            grip_limited,
            slope_rad: slope,
            brake,
            yaw_rate_radps,
            x_m,
            y_m,
            curvature: report,
            accel_long,
            gl_lateral,
            grip,
            gl_samples,
        })
    }

    /// Number of grid nodes N.
    pub fn n(&self) -> usize {
        self.s_m.len()
    }

    /// The grip-limited nodes as g-g points: the lap's limit on its distance grid, which
    /// [`crate::envelope::check_envelope`] reads band by band (the 95th percentile of
    /// their normalised radius is issue 21's acceptance on real laps).
    pub fn grip_limited_nodes(&self) -> Vec<GlPoint> {
        (0..self.n())
            .filter(|&k| self.grip_limited[k])
            .map(|k| GlPoint {
                v: self.v_mps[k],
                a_lat: self.a_lat_mps2[k],
                a_p: self.a_p_mps2[k],
            })
            .collect()
    }

    /// The lap's grid profile for the optimal-control problems: its curvature and slope,
    /// speed unbounded.
    pub fn profile(&self) -> GridProfile {
        GridProfile {
            ds: self.ds,
            s_m: self.s_m.clone(),
            gamma: self.gamma_1pm.clone(),
            slope: self.slope_rad.clone(),
            v_max: vec![f64::INFINITY; self.n()],
        }
    }

    /// The table as a polars DataFrame.
    pub fn to_dataframe(&self) -> Result<DataFrame> {
        let f = |name: &str, v: &[f64]| Column::new(name.into(), v);
        let mut cols = vec![
            f("s_m", &self.s_m),
            f("t_s", &self.t_s),
            f("v_mps", &self.v_mps),
            f("a_long_mps2", &self.a_long_mps2),
            f("a_lat_mps2", &self.a_lat_mps2),
            f("a_p_mps2", &self.a_p_mps2),
            f("gamma_1pm", &self.gamma_1pm),
            f("throttle", &self.throttle),
            Column::new("grip_limited".into(), &self.grip_limited),
            f("slope_rad", &self.slope_rad),
        ];
        for (name, c) in [
            ("brake", &self.brake),
            ("yaw_rate_radps", &self.yaw_rate_radps),
            ("x_m", &self.x_m),
            ("y_m", &self.y_m),
        ] {
            if let Some(c) = c {
                cols.push(f(name, c));
            }
        }
        DataFrame::new(self.n(), cols).map_err(|e| Error::model("lap table", e.to_string()))
    }

    /// Writes the table to `.parquet` or `.csv` (by extension), atomically.
    pub fn export(&self, path: &Path) -> Result<()> {
        self.stage_export(path)?.commit()
    }

    /// The table as `.parquet` or `.csv` (by extension), staged: complete but not yet
    /// visible under `path` (see [`crate::atomic`]).
    pub fn stage_export(&self, path: &Path) -> Result<Staged> {
        let mut df = self.to_dataframe()?;
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let fail = |e: PolarsError| Error::io(path, std::io::Error::other(e.to_string()));
        let staged = match ext.as_deref() {
            Some("parquet") => stage(path, |file| {
                ParquetWriter::new(file)
                    .finish(&mut df)
                    .map(|_| ())
                    .map_err(fail)
            }),
            Some("csv") => stage(path, |file| {
                CsvWriter::new(file).finish(&mut df).map_err(fail)
            }),
            _ => Err(Error::input(
                path,
                "extension",
                "--export-table needs a .parquet or .csv file name",
            )),
        }?;
        Ok(staged.0)
    }
}
