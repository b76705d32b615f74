//! The rows of the batch dataset and their Parquet files: [`LapRow`] (one per lap of a
//! session, or one error row for a session that could not be studied) and
//! [`SegmentRow`] (time lost per segment of each studied lap, a long table), built from
//! a [`Study`] and written through polars, staged atomically. Every row carries the
//! lapmcap version and the study options' hash (DESIGN-level contract of the dataset:
//! the column names below are what queries use; extend, never rename).

use std::path::Path;

use polars::prelude::*;
use serde::Serialize;

use crate::atomic::{stage, Staged};
use crate::error::{Error, Result};
use crate::lap::LapInfo;
use crate::study::Study;

/// The lapmcap version written in every row.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// What identifies a session's rows: its id, the file, and the hashes of the run.
#[derive(Debug, Clone, Serialize)]
pub struct SessionKey {
    /// `event/session`, the two hive partition values.
    pub session_id: String,
    pub event: String,
    pub session: String,
    /// The input file as the manifest resolved it.
    pub input: String,
    /// BLAKE3 of the input's bytes (hex), `None` when the file could not be read.
    pub input_hash: Option<String>,
    /// BLAKE3 of the study options (hex).
    pub options_hash: String,
}

/// One lap of a session (or the error row of a session).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LapRow {
    pub lap: Option<i64>,
    /// "flying", "slow", "out-lap", "in-lap", "incomplete", "whole".
    pub kind: Option<String>,
    pub complete: Option<bool>,
    /// Whether the lap was studied (envelope, P1, P3) and its study succeeded.
    pub studied: bool,
    /// Clock time between the lap's crossings [s] (every lap).
    pub lap_time_s: Option<f64>,
    /// Distance covered [m] (every lap).
    pub lap_length_m: Option<f64>,
    /// The contract's measured time: the Euler sum on the grid [s] (studied laps).
    pub measured_s: Option<f64>,
    /// The clock time of the lap on the grid [s] (studied laps).
    pub measured_clock_s: Option<f64>,
    pub p1_s: Option<f64>,
    pub p3_s: Option<f64>,
    pub p1_status: Option<String>,
    pub p3_status: Option<String>,
    /// The lap's refusals (defects beyond the repair limits), "; "-joined.
    pub refusals: Option<String>,
    /// Why the lap (or the session) was not studied.
    pub error: Option<String>,
    pub envelope_c1: Option<f64>,
    pub envelope_c2: Option<f64>,
    pub envelope_c3: Option<f64>,
    pub envelope_r_pos: Option<f64>,
    pub envelope_r_neg: Option<f64>,
    pub envelope_source: Option<String>,
    pub kappa: Option<f64>,
    /// The vehicle the optima used (a file's name, or the identified car's).
    pub vehicle: Option<String>,
    /// The car identified from the log (`--identify-vehicle`).
    pub identified_power_per_mass_wpkg: Option<f64>,
    pub identified_drag_per_mass_1pm: Option<f64>,
    pub identified_roll_coeff: Option<f64>,
    pub identified_top_speed_mps: Option<f64>,
    /// The three segments with the largest loss against Problem 1, largest first.
    pub loss: [(Option<String>, Option<f64>); 3],
    /// Repairs and accepted findings, "; "-joined.
    pub warnings: Option<String>,
}

fn joined(v: &[String]) -> Option<String> {
    (!v.is_empty()).then(|| v.join("; "))
}

/// A serde enum's name ("flying", "out-lap").
pub(crate) fn tag<T: Serialize>(v: &T) -> Option<String> {
    serde_json::to_value(v)
        .ok()
        .and_then(|x| x.as_str().map(str::to_string))
}

impl LapRow {
    /// The row of a lap that was not studied (not complete, or its study failed with
    /// `error`).
    pub fn unstudied(lap: &LapInfo, error: Option<String>) -> LapRow {
        LapRow {
            lap: Some(lap.number),
            kind: tag(&lap.kind),
            complete: Some(lap.complete),
            lap_time_s: Some(lap.time_s),
            lap_length_m: Some(lap.length_m),
            refusals: joined(&lap.refusals),
            error,
            ..LapRow::default()
        }
    }

    /// The error row of a session that could not be studied.
    pub fn failed(error: String) -> LapRow {
        LapRow {
            error: Some(error),
            ..LapRow::default()
        }
    }

    /// The row of a studied lap.
    pub fn studied(study: &Study) -> LapRow {
        let lap = &study.lap;
        let t = &study.table;
        let e = &study.envelope;
        let opt = study.optimal.as_ref();
        let id = study.identified.as_ref();
        let mut loss: [(Option<String>, Option<f64>); 3] = Default::default();
        for (slot, s) in loss.iter_mut().zip(study.segments.largest_losses(3)) {
            *slot = (Some(s.name.clone()), s.loss_p1_s);
        }
        LapRow {
            studied: true,
            measured_s: Some(t.euler_time_s),
            measured_clock_s: Some(t.clock_time_s),
            p1_s: opt.map(|o| o.p1.lap_time_s),
            p3_s: opt.map(|o| o.p3.lap_time_s),
            p1_status: opt.map(|o| o.p1.solver.status.clone()),
            p3_status: opt.map(|o| o.p3.solver.status.clone()),
            envelope_c1: Some(e.envelope.c1),
            envelope_c2: Some(e.envelope.c2),
            envelope_c3: Some(e.envelope.c3),
            envelope_r_pos: Some(e.envelope.r_pos),
            envelope_r_neg: Some(e.envelope.r_neg),
            envelope_source: Some(e.source.clone()),
            kappa: Some(e.kappa),
            vehicle: Some(study.vehicle.name.clone()),
            identified_power_per_mass_wpkg: id.map(|i| i.power_per_mass_wpkg),
            identified_drag_per_mass_1pm: id.map(|i| i.drag_per_mass_1pm),
            identified_roll_coeff: id.map(|i| i.roll_coeff),
            identified_top_speed_mps: id.map(|i| i.top_speed_mps),
            loss,
            warnings: joined(&study.warnings),
            ..LapRow::unstudied(lap, None)
        }
    }
}

/// Time lost in one segment of a studied lap.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentRow {
    pub lap: i64,
    /// "T1", "S2", … or a given sector's name.
    pub segment: String,
    /// "corner", "straight", "sector".
    pub kind: String,
    pub direction: Option<String>,
    pub s_start_m: f64,
    pub s_end_m: f64,
    pub measured_s: f64,
    pub p1_s: Option<f64>,
    pub p3_s: Option<f64>,
    /// Measured − P1 time [s] (> 0: Problem 1 is faster here).
    pub loss_p1_s: Option<f64>,
    pub loss_p3_s: Option<f64>,
    pub measured_v_min_mps: f64,
    pub p1_v_min_mps: Option<f64>,
}

impl SegmentRow {
    /// The segments of a studied lap, in lap order.
    pub fn of(study: &Study) -> Vec<SegmentRow> {
        study
            .segments
            .segments
            .iter()
            .map(|s| SegmentRow {
                lap: study.lap.number,
                segment: s.name.clone(),
                kind: tag(&s.kind).unwrap_or_default(),
                direction: s.direction.clone(),
                s_start_m: s.s_start_m,
                s_end_m: s.s_end_m,
                measured_s: s.measured.time_s,
                p1_s: s.p1.map(|p| p.time_s),
                p3_s: s.p3.map(|p| p.time_s),
                loss_p1_s: s.loss_p1_s,
                loss_p3_s: s.loss_p3_s,
                measured_v_min_mps: s.measured.v_min_mps,
                p1_v_min_mps: s.p1.map(|p| p.v_min_mps),
            })
            .collect()
    }
}

/// Columns of one table, added in order.
struct Frame {
    n: usize,
    cols: Vec<Column>,
}

impl Frame {
    fn new(key: &SessionKey, n: usize) -> Frame {
        let mut f = Frame {
            n,
            cols: Vec::new(),
        };
        let same = |v: &str| vec![v.to_string(); n];
        f.push(Column::new("session_id".into(), same(&key.session_id)));
        // `event` is the hive partition (the directory); `session` is in the file name,
        // which hive readers do not parse, so it is a column.
        f.push(Column::new("session".into(), same(&key.session)));
        f.push(Column::new("input".into(), same(&key.input)));
        f.push(Column::new(
            "input_hash".into(),
            vec![key.input_hash.clone(); n],
        ));
        f.push(Column::new("options_hash".into(), same(&key.options_hash)));
        f.push(Column::new("lapmcap_version".into(), same(VERSION)));
        f
    }

    fn push(&mut self, c: Column) {
        self.cols.push(c);
    }

    fn finish(self) -> Result<DataFrame> {
        DataFrame::new(self.n, self.cols).map_err(|e| Error::model("batch table", e.to_string()))
    }
}

/// The laps table of one session.
pub fn laps_frame(key: &SessionKey, rows: &[LapRow]) -> Result<DataFrame> {
    let mut f = Frame::new(key, rows.len());
    macro_rules! col {
        ($name:literal, $e:expr) => {
            f.push(Column::new(
                $name.into(),
                rows.iter().map($e).collect::<Vec<_>>(),
            ))
        };
    }
    col!("lap", |r| r.lap);
    col!("kind", |r| r.kind.clone());
    col!("complete", |r| r.complete);
    col!("studied", |r| r.studied);
    col!("lap_time_s", |r| r.lap_time_s);
    col!("lap_length_m", |r| r.lap_length_m);
    col!("measured_s", |r| r.measured_s);
    col!("measured_clock_s", |r| r.measured_clock_s);
    col!("p1_s", |r| r.p1_s);
    col!("p3_s", |r| r.p3_s);
    col!("p1_status", |r| r.p1_status.clone());
    col!("p3_status", |r| r.p3_status.clone());
    col!("refusals", |r| r.refusals.clone());
    col!("error", |r| r.error.clone());
    col!("envelope_c1", |r| r.envelope_c1);
    col!("envelope_c2", |r| r.envelope_c2);
    col!("envelope_c3", |r| r.envelope_c3);
    col!("envelope_r_pos", |r| r.envelope_r_pos);
    col!("envelope_r_neg", |r| r.envelope_r_neg);
    col!("envelope_source", |r| r.envelope_source.clone());
    col!("kappa", |r| r.kappa);
    col!("vehicle", |r| r.vehicle.clone());
    col!("identified_power_per_mass_wpkg", |r| r
        .identified_power_per_mass_wpkg);
    col!("identified_drag_per_mass_1pm", |r| r
        .identified_drag_per_mass_1pm);
    col!("identified_roll_coeff", |r| r.identified_roll_coeff);
    col!("identified_top_speed_mps", |r| r.identified_top_speed_mps);
    for (i, name) in ["loss1", "loss2", "loss3"].iter().enumerate() {
        f.push(Column::new(
            format!("{name}_segment").into(),
            rows.iter().map(|r| r.loss[i].0.clone()).collect::<Vec<_>>(),
        ));
        f.push(Column::new(
            format!("{name}_s").into(),
            rows.iter().map(|r| r.loss[i].1).collect::<Vec<_>>(),
        ));
    }
    col!("warnings", |r| r.warnings.clone());
    f.finish()
}

/// The segments table of one session.
pub fn segments_frame(key: &SessionKey, rows: &[SegmentRow]) -> Result<DataFrame> {
    let mut f = Frame::new(key, rows.len());
    macro_rules! col {
        ($name:literal, $e:expr) => {
            f.push(Column::new(
                $name.into(),
                rows.iter().map($e).collect::<Vec<_>>(),
            ))
        };
    }
    col!("lap", |r| r.lap);
    col!("segment", |r| r.segment.clone());
    col!("kind", |r| r.kind.clone());
    col!("direction", |r| r.direction.clone());
    col!("s_start_m", |r| r.s_start_m);
    col!("s_end_m", |r| r.s_end_m);
    col!("measured_s", |r| r.measured_s);
    col!("p1_s", |r| r.p1_s);
    col!("p3_s", |r| r.p3_s);
    col!("loss_p1_s", |r| r.loss_p1_s);
    col!("loss_p3_s", |r| r.loss_p3_s);
    col!("measured_v_min_mps", |r| r.measured_v_min_mps);
    col!("p1_v_min_mps", |r| r.p1_v_min_mps);
    f.finish()
}

/// `df` as a Parquet file at `path`, staged (complete, not yet visible); the parent
/// directory is created.
pub fn stage_parquet(path: &Path, mut df: DataFrame) -> Result<Staged> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let fail = |e: PolarsError| Error::io(path, std::io::Error::other(e.to_string()));
    let (s, ()) = stage(path, |file| {
        ParquetWriter::new(file)
            .finish(&mut df)
            .map(|_| ())
            .map_err(fail)
    })?;
    Ok(s)
}

/// `df` as the bytes of a Parquet file (for callers that hand tables on in memory).
pub fn parquet_bytes(mut df: DataFrame) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf)
        .finish(&mut df)
        .map_err(|e| Error::model("parquet", e.to_string()))?;
    Ok(buf)
}
