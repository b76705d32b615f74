//! `lapmcap sweep` (issue 22): Problem 1's lap time over the product of fuel targets,
//! battery delta targets, grip scales and masses on one grid, from a curvature profile
//! and an envelope (as `lapmcap solve` takes them) or from a logged lap (as `ingest`
//! studies it, stopping after the envelope). The axes (`A:B:N`, [`AxisRange`]), the
//! request, the report (its JSON has `schema_version`, `schemas/lapmcap.sweep.schema.json`)
//! and the report as a table (CSV or Parquet through polars). The solving itself is
//! [`crate::ocp::sweep`].

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use crate::atomic::{stage, Staged};
use crate::envelope::{read_envelope_json, Envelope};
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::ocp::{
    self, grid_points, PointResult, SweepOptions, SWEEP_FAILED, SWEEP_FULL, SWEEP_PERSISTENT,
};
use crate::study::{Input, Progress, Study, StudyOptions};
use crate::vehicle::Vehicle;

/// The version of the sweep document (semver): the major version changes when a key is
/// removed or changes meaning, the minor when keys are added.
pub const SWEEP_SCHEMA_VERSION: &str = "1.0.0";

/// N evenly spaced values from A to B (`A:B:N`; a single value `X` is `X:X:1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRange {
    pub start: f64,
    pub end: f64,
    pub count: usize,
}

impl AxisRange {
    /// A single value.
    pub fn single(x: f64) -> AxisRange {
        AxisRange {
            start: x,
            end: x,
            count: 1,
        }
    }

    /// The values, A first, B last.
    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.start];
        }
        let h = (self.end - self.start) / (self.count - 1) as f64;
        (0..self.count)
            .map(|i| {
                if i + 1 == self.count {
                    self.end
                } else {
                    self.start + h * i as f64
                }
            })
            .collect()
    }
}

impl std::str::FromStr for AxisRange {
    type Err = String;
    /// `A:B:N` with A ≤ B finite and N ≥ 1 (N = 1 needs A = B), or `X`.
    fn from_str(s: &str) -> std::result::Result<AxisRange, String> {
        let num = |t: &str, what: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{what} '{t}' is not a finite number (expected A:B:N)"))
        };
        let parts: Vec<&str> = s.split(':').collect();
        let r = match parts.as_slice() {
            [x] => AxisRange::single(num(x, "value")?),
            [a, b, n] => {
                let count: usize = n
                    .trim()
                    .parse()
                    .map_err(|_| format!("count '{n}' is not a whole number (expected A:B:N)"))?;
                AxisRange {
                    start: num(a, "start")?,
                    end: num(b, "end")?,
                    count,
                }
            }
            _ => return Err(format!("'{s}' is not A:B:N or a single value")),
        };
        if r.count == 0 {
            return Err("the count N must be at least 1".into());
        }
        if r.end < r.start {
            return Err(format!(
                "the range must run upwards (A <= B), got {} to {}",
                r.start, r.end
            ));
        }
        if r.count == 1 && r.end != r.start {
            return Err(format!(
                "one value (N = 1) needs A = B, got {} and {}",
                r.start, r.end
            ));
        }
        if r.count > 1 && r.end == r.start {
            return Err(format!("N = {} values need A < B", r.count));
        }
        Ok(r)
    }
}

/// Where the lap of a sweep comes from.
#[derive(Debug, Clone)]
pub enum SweepInput {
    /// A curvature CSV and an envelope JSON, as `lapmcap solve` takes them.
    Profile {
        curvature: PathBuf,
        envelope: PathBuf,
    },
    /// A logged session, studied as `ingest` does up to the envelope (its grid, its
    /// lap, its envelope or `--envelope`, its vehicle).
    Lap {
        input: PathBuf,
        study: Box<StudyOptions>,
    },
}

/// What `lapmcap sweep` is asked to do.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    pub input: SweepInput,
    /// Grid spacing [m] (with a LAP: the study's table spacing).
    pub ds: f64,
    /// The car (with a LAP: the study's).
    pub vehicle: Vehicle,
    /// Fuel energy targets [MJ].
    pub fuel_mj: AxisRange,
    /// Battery delta targets [MJ]; default: the vehicle's.
    pub battery_delta_mj: Option<AxisRange>,
    /// Grip scales κ; default 1.
    pub kappa: Option<AxisRange>,
    /// Masses [kg]; default: the vehicle's.
    pub mass_kg: Option<AxisRange>,
    pub options: SweepOptions,
}

/// How many points took each path.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PathCounts {
    pub persistent: usize,
    pub full: usize,
    pub failed: usize,
}

/// The sweep's outcome (the JSON of `sweep --json`; read back by [`read_sweep_json`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepReport {
    /// [`SWEEP_SCHEMA_VERSION`].
    pub schema_version: String,
    /// The curvature CSV or the logged session.
    pub input: String,
    pub vehicle: String,
    pub envelope: Envelope,
    /// Where the envelope came from (its file, or "fit").
    pub envelope_source: String,
    pub ds_m: f64,
    pub n_nodes: usize,
    pub lap_length_m: f64,
    /// The axes' values, as swept.
    pub fuel_mj: Vec<f64>,
    pub battery_delta_mj: Vec<f64>,
    pub kappa: Vec<f64>,
    pub mass_kg: Vec<f64>,
    /// Workers (one persistent solver each).
    pub workers: usize,
    pub persistent: bool,
    pub paths: PathCounts,
    /// Wall time of the solves [s].
    pub wall_s: f64,
    /// Every point, mass outermost, then κ, the battery target, and fuel fastest.
    pub points: Vec<PointResult>,
}

/// One curve of a sweep: the solved points of one (battery target, κ, mass), by fuel.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCurve {
    /// "ΔE_b = -1.00 MJ", with κ and the mass when those are swept.
    pub label: String,
    pub battery_delta_mj: f64,
    pub kappa: f64,
    pub mass_kg: f64,
    /// (fuel [MJ], lap time [s], dT/dE_f, dT/dΔE_b [s/MJ]) of the solved points, by fuel.
    pub rows: Vec<(f64, f64, Option<f64>, Option<f64>)>,
}

impl SweepReport {
    /// The curves of the front: one per (battery target, κ, mass), mass outermost, then
    /// κ, then the battery target (the order of the points); failed points left out.
    pub fn curves(&self) -> Vec<SweepCurve> {
        let mut out = Vec::new();
        for &m in &self.mass_kg {
            for &k in &self.kappa {
                for &b in &self.battery_delta_mj {
                    let mut label = format!("ΔE_b = {b:.2} MJ");
                    if self.kappa.len() > 1 {
                        label.push_str(&format!(", κ = {k:.3}"));
                    }
                    if self.mass_kg.len() > 1 {
                        label.push_str(&format!(", m = {m:.0} kg"));
                    }
                    let mut rows: Vec<_> = self
                        .points
                        .iter()
                        .filter(|p| p.mass_kg == m && p.kappa == k && p.battery_delta_mj == b)
                        .filter_map(|p| {
                            p.lap_time_s.map(|t| {
                                (p.fuel_mj, t, p.dt_dfuel_s_per_mj, p.dt_dbattery_s_per_mj)
                            })
                        })
                        .collect();
                    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
                    out.push(SweepCurve {
                        label,
                        battery_delta_mj: b,
                        kappa: k,
                        mass_kg: m,
                        rows,
                    });
                }
            }
        }
        out
    }

    /// The points that failed.
    pub fn failed(&self) -> usize {
        self.paths.failed
    }

    /// The points as a polars DataFrame (the point keys of the JSON as columns).
    pub fn to_dataframe(&self) -> Result<DataFrame> {
        let p = &self.points;
        let f = |name: &str, v: Vec<f64>| Column::new(name.into(), v);
        let o = |name: &str, v: Vec<Option<f64>>| Column::new(name.into(), v);
        let cols = vec![
            f("fuel_mj", p.iter().map(|r| r.fuel_mj).collect()),
            f(
                "battery_delta_mj",
                p.iter().map(|r| r.battery_delta_mj).collect(),
            ),
            f("kappa", p.iter().map(|r| r.kappa).collect()),
            f("mass_kg", p.iter().map(|r| r.mass_kg).collect()),
            o("lap_time_s", p.iter().map(|r| r.lap_time_s).collect()),
            o(
                "dT_dfuel_s_per_mj",
                p.iter().map(|r| r.dt_dfuel_s_per_mj).collect(),
            ),
            o(
                "dT_dbattery_s_per_mj",
                p.iter().map(|r| r.dt_dbattery_s_per_mj).collect(),
            ),
            Column::new(
                "status".into(),
                p.iter().map(|r| r.status.as_str()).collect::<Vec<_>>(),
            ),
            Column::new(
                "tight".into(),
                p.iter().map(|r| r.tight).collect::<Vec<_>>(),
            ),
            Column::new(
                "path".into(),
                p.iter().map(|r| r.path.as_str()).collect::<Vec<_>>(),
            ),
            f("wall_s", p.iter().map(|r| r.wall_s).collect()),
        ];
        DataFrame::new(p.len(), cols).map_err(|e| Error::model("sweep table", e.to_string()))
    }

    /// The points as CSV (`parquet` false) or Parquet, staged at `path` (see
    /// [`crate::atomic`]).
    pub fn stage_table(&self, path: &Path, parquet: bool) -> Result<Staged> {
        let mut df = self.to_dataframe()?;
        let fail = |e: PolarsError| Error::io(path, std::io::Error::other(e.to_string()));
        let staged = if parquet {
            stage(path, |file| {
                ParquetWriter::new(file)
                    .finish(&mut df)
                    .map(|_| ())
                    .map_err(fail)
            })
        } else {
            stage(path, |file| {
                CsvWriter::new(file).finish(&mut df).map_err(fail)
            })
        }?;
        Ok(staged.0)
    }
}

/// Reads the document `lapmcap sweep --json` wrote (for `lapmcap report --sweep`):
/// refused with the field at fault when it is not JSON, another major schema version,
/// or points that do not lie on its axes.
pub fn read_sweep_json(path: &Path) -> Result<SweepReport> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(path, "sweep", format!("not JSON: {e}")))?;
    let major = |s: &str| s.split('.').next().and_then(|m| m.parse::<u64>().ok());
    let ours = major(SWEEP_SCHEMA_VERSION);
    match v.get("schema_version").and_then(|x| x.as_str()) {
        Some(found) if major(found) == ours => {}
        Some(found) => {
            return Err(Error::input(
                path,
                "schema_version",
                format!("the sweep is schema {found}, this lapmcap reads major version {} ({SWEEP_SCHEMA_VERSION}); run the sweep again with this lapmcap", ours.unwrap_or(0)),
            ))
        }
        None => {
            return Err(Error::input(
                path,
                "schema_version",
                "missing: not a document of `lapmcap sweep --json`",
            ))
        }
    }
    let r: SweepReport =
        serde_json::from_value(v).map_err(|e| Error::input(path, "sweep", e.to_string()))?;
    let axes = [
        ("fuel_mj", &r.fuel_mj),
        ("battery_delta_mj", &r.battery_delta_mj),
        ("kappa", &r.kappa),
        ("mass_kg", &r.mass_kg),
    ];
    for (name, values) in axes {
        if values.is_empty() || values.iter().any(|x| !x.is_finite()) {
            return Err(Error::input(
                path,
                name,
                "the axis needs at least one value, all finite",
            ));
        }
    }
    let want: usize = axes.iter().map(|(_, v)| v.len()).product();
    if r.points.len() != want {
        return Err(Error::input(
            path,
            "points",
            format!(
                "{} points for axes of {} values in all",
                r.points.len(),
                want
            ),
        ));
    }
    for (i, p) in r.points.iter().enumerate() {
        let on_axes = r.fuel_mj.contains(&p.fuel_mj)
            && r.battery_delta_mj.contains(&p.battery_delta_mj)
            && r.kappa.contains(&p.kappa)
            && r.mass_kg.contains(&p.mass_kg);
        let finite = [p.lap_time_s, p.dt_dfuel_s_per_mj, p.dt_dbattery_s_per_mj]
            .iter()
            .all(|x| x.is_none_or(f64::is_finite));
        if !on_axes || !finite {
            return Err(Error::input(
                path,
                format!("points[{i}]"),
                if on_axes {
                    "a lap time or dual is not finite"
                } else {
                    "the point is not on the sweep's axes"
                },
            ));
        }
    }
    Ok(r)
}

/// The lap, envelope and car of a request.
fn lap_of(
    req: &SweepRequest,
    progress: &dyn Progress,
) -> Result<(String, GridProfile, Envelope, String, Vehicle)> {
    lap_input(&req.input, req.ds, &req.vehicle, progress)
}

/// The lap (its name, grid, envelope, the envelope's source and the car) of `input`:
/// shared by `sweep` and `plan`.
pub(crate) fn lap_input(
    input: &SweepInput,
    ds: f64,
    vehicle: &Vehicle,
    progress: &dyn Progress,
) -> Result<(String, GridProfile, Envelope, String, Vehicle)> {
    match input {
        SweepInput::Profile {
            curvature,
            envelope,
        } => {
            crate::lap::profile::check_ds(ds)?;
            let profile = GridProfile::read_csv(curvature, ds)?;
            let env = read_envelope_json(envelope)?;
            Ok((
                curvature.display().to_string(),
                profile,
                env,
                envelope.display().to_string(),
                vehicle.clone(),
            ))
        }
        SweepInput::Lap { input, study } => {
            let opts = StudyOptions {
                solve: false,
                ..(**study).clone()
            };
            let opened = Input::open(input)?;
            let st = Study::run(&opened, &opts, progress)?;
            Ok((
                input.display().to_string(),
                st.table.profile(),
                st.envelope.envelope,
                st.envelope.source.clone(),
                st.vehicle.clone(),
            ))
        }
    }
}

/// Runs the sweep: reads the lap, solves every point (progress stage "sweep", one unit
/// per point) and reports them.
pub fn run_sweep(req: &SweepRequest, progress: &dyn Progress) -> Result<SweepReport> {
    let (input, profile, envelope, envelope_source, vehicle) = lap_of(req, progress)?;
    let fuel = req.fuel_mj.values();
    let battery = match req.battery_delta_mj {
        Some(r) => r.values(),
        None => vec![vehicle
            .targets
            .as_ref()
            .map_or(0.0, |t| t.batt_delta_j / 1e6)],
    };
    let kappa = req.kappa.map_or(vec![1.0], |r| r.values());
    let mass = req
        .mass_kg
        .map_or(vec![vehicle.chassis.mass_kg], |r| r.values());
    let points = grid_points(&fuel, &battery, &kappa, &mass);
    let total = points.len() as u64;
    let done = AtomicU64::new(0);
    progress.update("sweep", 0, total);
    let tick = || {
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        progress.update("sweep", d, total);
    };
    let t = Instant::now();
    let results = ocp::sweep(&profile, &vehicle, &envelope, &points, &req.options, &tick)?;
    let wall_s = t.elapsed().as_secs_f64();
    progress.finish("sweep");
    let mut paths = PathCounts::default();
    for r in &results {
        match r.path.as_str() {
            SWEEP_PERSISTENT => paths.persistent += 1,
            SWEEP_FULL => paths.full += 1,
            SWEEP_FAILED => paths.failed += 1,
            _ => {}
        }
    }
    let workers = match req.options.workers {
        0 => rayon::current_num_threads(),
        w => w,
    }
    .clamp(1, points.len().max(1));
    Ok(SweepReport {
        schema_version: SWEEP_SCHEMA_VERSION.to_string(),
        input,
        vehicle: vehicle.name.clone(),
        envelope,
        envelope_source,
        ds_m: profile.ds,
        n_nodes: profile.n(),
        lap_length_m: profile.lap_length(),
        fuel_mj: fuel,
        battery_delta_mj: battery,
        kappa,
        mass_kg: mass,
        workers,
        persistent: req.options.persistent,
        paths,
        wall_s,
        points: results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_refuse_what_is_not_an_upward_range() {
        let r: AxisRange = "60:90:7".parse().unwrap();
        assert_eq!(r.values(), vec![60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0]);
        let r: AxisRange = "-2:0:5".parse().unwrap();
        assert_eq!(r.values(), vec![-2.0, -1.5, -1.0, -0.5, 0.0]);
        assert_eq!("75".parse::<AxisRange>().unwrap().values(), vec![75.0]);
        assert_eq!("75:75:1".parse::<AxisRange>().unwrap().values(), vec![75.0]);
        for (bad, why) in [
            ("90:60:7", "upwards"),
            ("60:90:0", "at least 1"),
            ("60:90", "A:B:N"),
            ("60:90:x", "whole number"),
            ("60:nan:3", "finite"),
            ("60:90:1", "N = 1"),
            ("60:60:3", "A < B"),
        ] {
            let e = bad.parse::<AxisRange>().unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
