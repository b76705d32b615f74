//! The Rerun recording `<stem>.rrd` (DESIGN.md, "Data contracts"): the measured lap, the
//! Problem 1 and 3 optima and their differences on two timelines (`distance_m`, the grid
//! position s in whole metres, and `lap_time`, the measured lap's time at s), the power
//! split and the battery and fuel energy, the g-g diagram with the fitted half-ellipses,
//! the track map coloured by Δv, and a default blueprint that lays these out. The
//! recording is encoded in memory, finished (footer included) and then written atomically.
//!
//! Entity paths: `measured/…`, `p1/…`, `p3/…` (speed, accelerations, grip-limited
//! state), `delta/p1|p3/dv|dt`, `energy/p1|p3/battery|fuel` and
//! `energy/p1|p3/power/engine|mguk|mguh|brakes`, `envelope/…` (g-g), `track/…` and
//! `summary`. (`sweep.rs`: the recording of `lapmcap sweep`, `DIR/sweep.rrd`; `plan.rs`: the recording of
//! `lapmcap plan`, `DIR/plan.rrd`.) 2-D views in Rerun point y down, so the g-g diagram shows −a_p and the track
//! map −y: forward acceleration and north point up on screen.

mod blueprint;
mod gg;
mod laps;
pub mod plan;
mod style;
pub mod sweep;
mod track;

use std::fmt::Display;
use std::path::Path;

use rerun::blueprint::components::TimeRange as TimeRangeComponent;
use rerun::blueprint::{Blueprint, BlueprintActivation};
use rerun::components::MediaType;
use rerun::datatypes::TimeRange;
use rerun::external::re_log_types::BlueprintActivationCommand;
use rerun::external::re_sdk_types::blueprint::archetypes::{ScalarAxis, TimeAxis};
use rerun::external::re_sdk_types::components::Range1D;
use rerun::log::LogMsg;
use rerun::{
    AsComponents, Points2D, Radius, RecordingStream, RecordingStreamBuilder, Scalars,
    SerializedComponentColumn, SeriesLines, StateChange, StateConfiguration, TextDocument,
    TimeColumn,
};

use crate::error::{Error, Result};
use crate::lap::LapTable;
use crate::ocp::Solution;
use crate::study::Study;
use style::{rgb, FREE, FREE_STATE, GL_STATE, GRIP};

/// The application id of every lapmcap recording.
pub const APPLICATION_ID: &str = "lapmcap";
/// The distance timeline: s of the grid node, rounded to whole metres (sequence).
pub const DISTANCE_TIMELINE: &str = "distance_m";
/// The time timeline: the measured lap's time since its start at s (duration).
pub const TIME_TIMELINE: &str = "lap_time";

/// Writes the recording of `study` to `path` atomically: a temporary file in the same
/// directory is renamed into place once the complete recording (with its footer) is on disk.
pub fn write_rrd(path: &Path, study: &Study) -> Result<()> {
    stage_rrd(path, study)?.commit()
}

/// [`write_rrd`], staged: complete but not yet visible under `path`.
pub fn stage_rrd(path: &Path, study: &Study) -> Result<crate::atomic::Staged> {
    use std::io::Write;
    let bytes = encode_rrd(path, study)?;
    let (staged, ()) = crate::atomic::stage(path, |f| {
        f.write_all(&bytes).map_err(|e| Error::io(path, e))
    })?;
    Ok(staged)
}

/// The complete `.rrd` file of `study` (recording and blueprint stores, footer included);
/// `path` names the destination in error messages and the recording's name.
pub fn encode_rrd(path: &Path, study: &Study) -> Result<Vec<u8>> {
    let fail = |e: &dyn Display| rerun_error(path, e);
    let name = study
        .input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "lap".into());
    let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .enabled(true) // whatever $RERUN says: the file is an output of the command
        .recording_name(name)
        .memory()
        .map_err(|e| fail(&e))?;
    let mut w = Writer {
        rec: &rec,
        path,
        logged: Vec::new(),
    };
    log_study(&mut w, study)?;
    let (layout, plots) = blueprint::blueprint(&w.logged, study.optimal.is_some());
    send_blueprint(&rec, layout, &plots).map_err(|e| fail(&e))?;
    finish(rec, storage, path)
}

/// Sends `layout` as the active and default blueprint of `rec`, with every time-series view
/// in `plots` spanning the whole lap. (The SDK's blueprint builder cannot set a view's time
/// axis, and the viewer's own default is a window around the time cursor; so the layout is
/// captured from an in-memory stream and the `TimeAxis` properties are added to its store.)
fn send_blueprint(
    rec: &RecordingStream,
    layout: Blueprint,
    plots: &[String],
) -> std::result::Result<(), String> {
    let plots: Vec<(String, Option<[f64; 2]>)> = plots.iter().map(|p| (p.clone(), None)).collect();
    send_blueprint_over(rec, layout, &plots, TimeRange::EVERYTHING)
}

/// [`send_blueprint`], every time-series view in `plots` spanning `range` of its timeline
/// and, where given, that range of its scalar axis.
fn send_blueprint_over(
    rec: &RecordingStream,
    layout: Blueprint,
    plots: &[(String, Option<[f64; 2]>)],
    range: TimeRange,
) -> std::result::Result<(), String> {
    let (capture, captured) = RecordingStreamBuilder::new(APPLICATION_ID)
        .enabled(true)
        .send_properties(false)
        .memory()
        .map_err(|e| e.to_string())?;
    layout
        .send(
            &capture,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(|e| e.to_string())?;
    let msgs = captured.take();
    let blueprint_id = msgs
        .iter()
        .find_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.blueprint_id.clone()),
            _ => None,
        })
        .ok_or("the blueprint builder sent no activation command")?;
    let mut out: Vec<LogMsg> = msgs
        .into_iter()
        .filter(|m| {
            m.store_id() == &blueprint_id && !matches!(m, LogMsg::BlueprintActivationCommand(_))
        })
        .collect();
    let (props, stored) = RecordingStreamBuilder::from_store_id(&blueprint_id)
        .enabled(true)
        .send_properties(false)
        .memory()
        .map_err(|e| e.to_string())?;
    props.set_time_sequence("blueprint", 0);
    let whole_lap = TimeAxis::new().with_view_range(TimeRangeComponent(range));
    for (view, y) in plots {
        props
            .log(format!("{view}/TimeAxis"), &whole_lap)
            .map_err(|e| e.to_string())?;
        if let Some([lo, hi]) = y {
            props
                .log(
                    format!("{view}/ScalarAxis"),
                    &ScalarAxis::new().with_range(Range1D::new(*lo, *hi)),
                )
                .map_err(|e| e.to_string())?;
        }
    }
    out.extend(
        stored
            .take()
            .into_iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..))),
    );
    rec.send_blueprint(
        out,
        BlueprintActivationCommand {
            blueprint_id,
            make_active: true,
            make_default: true,
        },
    );
    Ok(())
}

/// A recording's bytes: the stream flushed, then its memory sink drained.
pub(super) fn finish(
    rec: RecordingStream,
    storage: rerun::sink::MemorySinkStorage,
    path: &Path,
) -> Result<Vec<u8>> {
    let fail = |e: &dyn Display| rerun_error(path, e);
    rec.flush_blocking().map_err(|e| fail(&e))?;
    let bytes = storage.drain_as_bytes().map_err(|e| fail(&e))?;
    drop(storage);
    drop(rec);
    Ok(bytes)
}

/// A number with `prec` decimals, or "–" (the recordings' summaries).
pub(super) fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("–".to_string(), |x| format!("{x:.prec$}"))
}

fn rerun_error(path: &Path, e: &dyn Display) -> Error {
    Error::io(path, std::io::Error::other(format!("Rerun recording: {e}")))
}

/// The recording stream, the destination (for errors) and the entities logged so far
/// (the blueprint shows only views that have data).
struct Writer<'a> {
    rec: &'a RecordingStream,
    path: &'a Path,
    logged: Vec<String>,
}

/// The two timelines of a set of rows.
#[derive(Debug, Clone)]
struct Axis {
    distance_m: Vec<i64>,
    time_s: Vec<f64>,
}

impl Axis {
    /// The N grid nodes s_0..s_{N-1}.
    fn nodes(t: &LapTable) -> Axis {
        Axis {
            distance_m: t.s_m.iter().map(|s| s.round() as i64).collect(),
            time_s: t.t_s.clone(),
        }
    }

    /// The N+1 states s_0..s_N = lap length (energies, ΔT); the lap's end is at its clock time.
    fn states(t: &LapTable) -> Axis {
        let mut a = Axis::nodes(t);
        a.distance_m.push(t.lap_length_m.round() as i64);
        a.time_s.push(t.clock_time_s);
        a
    }

    /// The rows at `idx`.
    fn select(&self, idx: &[usize]) -> Axis {
        Axis {
            distance_m: idx.iter().map(|&k| self.distance_m[k]).collect(),
            time_s: idx.iter().map(|&k| self.time_s[k]).collect(),
        }
    }

    fn len(&self) -> usize {
        self.distance_m.len()
    }

    fn columns(&self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_sequence(DISTANCE_TIMELINE, self.distance_m.iter().copied()),
            TimeColumn::new_duration_secs(TIME_TIMELINE, self.time_s.iter().copied()),
        ]
    }
}

impl Writer<'_> {
    fn fail(&self, e: impl Display) -> Error {
        rerun_error(self.path, &e)
    }

    fn log_static(&mut self, entity: &str, data: &impl AsComponents) -> Result<()> {
        self.rec
            .log_static(entity, data)
            .map_err(|e| self.fail(e))?;
        self.note(entity);
        Ok(())
    }

    fn send(
        &mut self,
        entity: &str,
        axis: &Axis,
        columns: impl IntoIterator<Item = SerializedComponentColumn>,
    ) -> Result<()> {
        self.rec
            .send_columns(entity, axis.columns(), columns)
            .map_err(|e| self.fail(e))?;
        self.note(entity);
        Ok(())
    }

    fn note(&mut self, entity: &str) {
        if !self.logged.iter().any(|e| e == entity) {
            self.logged.push(entity.to_string());
        }
    }

    /// A styled line series: one scalar per row of `axis`.
    fn series(
        &mut self,
        entity: &str,
        axis: &Axis,
        values: &[f64],
        name: &str,
        color: [u8; 3],
        width: f32,
    ) -> Result<()> {
        if values.len() != axis.len() {
            return Err(self.fail(format!(
                "{entity}: {} values for {} rows",
                values.len(),
                axis.len()
            )));
        }
        self.log_static(
            entity,
            &SeriesLines::new()
                .with_names([name])
                .with_colors([rgb(color)])
                .with_widths([width]),
        )?;
        let cols = Scalars::new(values.iter().copied())
            .columns_of_unit_batches()
            .map_err(|e| self.fail(e))?;
        self.send(entity, axis, cols)
    }

    /// The grip-limited flags as state lanes, logged at each change of state.
    fn grip_state(&mut self, entity: &str, axis: &Axis, flags: &[bool]) -> Result<()> {
        if flags.len() != axis.len() {
            return Err(self.fail(format!(
                "{entity}: {} flags for {} nodes",
                flags.len(),
                axis.len()
            )));
        }
        self.log_static(
            entity,
            &StateConfiguration::new()
                .with_values([GL_STATE, FREE_STATE])
                .with_labels([GL_STATE, FREE_STATE])
                .with_colors([rgb(GRIP), rgb(FREE)]),
        )?;
        let changes: Vec<usize> = (0..flags.len())
            .filter(|&k| k == 0 || flags[k] != flags[k - 1])
            .collect();
        let states: Vec<&str> = changes
            .iter()
            .map(|&k| if flags[k] { GL_STATE } else { FREE_STATE })
            .collect();
        let cols = StateChange::new()
            .with_state(states)
            .columns_of_unit_batches()
            .map_err(|e| self.fail(e))?;
        self.send(entity, &axis.select(&changes), cols)
    }

    /// One 2-D point per row (a marker that follows the time cursor).
    fn cursor(
        &mut self,
        entity: &str,
        axis: &Axis,
        xy: &[[f32; 2]],
        color: [u8; 3],
        radius: f32,
    ) -> Result<()> {
        self.log_static(
            entity,
            &Points2D::update_fields()
                .with_colors([rgb(color)])
                .with_radii([Radius::new_ui_points(radius)])
                .with_draw_order(50.0),
        )?;
        let cols = Points2D::new(xy.iter().copied())
            .columns_of_unit_batches()
            .map_err(|e| self.fail(e))?;
        self.send(entity, axis, cols)
    }
}

fn log_study(w: &mut Writer<'_>, study: &Study) -> Result<()> {
    let t = &study.table;
    if t.n() == 0 || t.t_s.len() != t.n() || t.v_mps.len() != t.n() {
        return Err(w.fail("the lap table has no nodes or columns of unequal length"));
    }
    let nodes = Axis::nodes(t);
    laps::log_measured(w, t, &nodes)?;
    let d = &study.deltas;
    if let (Some(opt), Some(d1), Some(d3)) = (&study.optimal, &d.p1, &d.p3) {
        for (key, sol, delta) in [("p1", &opt.p1, d1), ("p3", &opt.p3, d3)] {
            check_grid(w, t, key, sol)?;
            laps::log_solution(w, t, &nodes, key, sol, delta)?;
        }
    }
    let dv_p1 = d.p1.as_ref().map(|d| d.dv.as_slice());
    gg::log_envelope(w, study, &nodes)?;
    track::log_track(w, t, &nodes, dv_p1)?;
    w.log_static(
        "summary",
        &TextDocument::new(blueprint::summary_markdown(study, dv_p1))
            .with_media_type(MediaType::markdown()),
    )
}

fn check_grid(w: &Writer<'_>, t: &LapTable, key: &str, sol: &Solution) -> Result<()> {
    let n = t.n();
    let ok = sol.v_mps.len() == n
        && sol.s_m.len() == n
        && sol.a_lat_mps2.len() == n
        && sol.a_p_mps2.len() == n
        && sol.grip_limited.len() == n
        && sol.v_mps.iter().all(|v| v.is_finite() && *v > 0.0);
    if ok {
        Ok(())
    } else {
        Err(w.fail(format!(
            "{key}: the solution has {} nodes (or a speed ≤ 0), the measured lap {n}",
            sol.v_mps.len()
        )))
    }
}
