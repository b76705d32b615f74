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
//! `summary`. 2-D views in Rerun point y down, so the g-g diagram shows −a_p and the track
//! map −y: forward acceleration and north point up on screen.

use std::f64::consts::PI;
use std::fmt::Display;
use std::path::Path;

use rerun::blueprint::components::TimeRange as TimeRangeComponent;
use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel,
    Spatial2DView, StateTimelineView, Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::components::MediaType;
use rerun::datatypes::TimeRange;
use rerun::external::re_log_types::BlueprintActivationCommand;
use rerun::external::re_sdk_types::blueprint::archetypes::TimeAxis;
use rerun::log::LogMsg;
use rerun::{
    AsComponents, Color, LineStrips2D, Points2D, Radius, RecordingStream, RecordingStreamBuilder,
    Scalars, SerializedComponentColumn, SeriesLines, StateChange, StateConfiguration, TextDocument,
    TimeColumn,
};

use super::Study;
use crate::error::{Error, Result};
use crate::ocp::Solution;
use crate::table::LapTable;

/// The application id of every lapmcap recording.
pub const APPLICATION_ID: &str = "lapmcap";
/// The distance timeline: s of the grid node, rounded to whole metres (sequence).
pub const DISTANCE_TIMELINE: &str = "distance_m";
/// The time timeline: the measured lap's time since its start at s (duration).
pub const TIME_TIMELINE: &str = "lap_time";

const MEASURED: [u8; 3] = [225, 225, 225];
const P1: [u8; 3] = [255, 140, 30];
const P3: [u8; 3] = [40, 175, 255];
const ENGINE: [u8; 3] = [235, 70, 70];
const MGUK: [u8; 3] = [70, 205, 95];
const MGUH: [u8; 3] = [180, 125, 240];
const BRAKES: [u8; 3] = [245, 205, 50];
const GRID: [u8; 3] = [110, 110, 110];
const GRIP: [u8; 3] = [230, 80, 60];
const FREE: [u8; 3] = [70, 70, 80];
const GL_STATE: &str = "grip-limited";
const FREE_STATE: &str = "not grip-limited";

/// Writes the recording of `study` to `path` atomically: a temporary file in the same
/// directory is renamed into place once the complete recording (with its footer) is on disk.
pub fn write_rrd(path: &Path, study: &Study<'_>) -> Result<()> {
    let bytes = encode_rrd(path, study)?;
    crate::output::write_bytes_atomic(path, &bytes)
}

/// The complete `.rrd` file of `study` (recording and blueprint stores, footer included);
/// `path` names the destination in error messages and the recording's name.
pub fn encode_rrd(path: &Path, study: &Study<'_>) -> Result<Vec<u8>> {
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
    let (layout, plots) = blueprint(&w.logged, study.optimal.is_some());
    send_blueprint(&rec, layout, &plots).map_err(|e| fail(&e))?;
    rec.flush_blocking().map_err(|e| fail(&e))?;
    let bytes = storage.drain_as_bytes().map_err(|e| fail(&e))?;
    drop(storage);
    drop(rec);
    Ok(bytes)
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
    let whole_lap = TimeAxis::new().with_view_range(TimeRangeComponent(TimeRange::EVERYTHING));
    for view in plots {
        props
            .log(format!("{view}/TimeAxis"), &whole_lap)
            .map_err(|e| e.to_string())?;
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

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// The label and colour of a problem.
fn problem_style(problem: &str) -> (&'static str, [u8; 3]) {
    if problem == "p3" {
        ("P3", P3)
    } else {
        ("P1", P1)
    }
}

fn log_study(w: &mut Writer<'_>, study: &Study<'_>) -> Result<()> {
    let t = study.table;
    if t.n() == 0 || t.t_s.len() != t.n() || t.v_mps.len() != t.n() {
        return Err(w.fail("the lap table has no nodes or columns of unequal length"));
    }
    let nodes = Axis::nodes(t);
    log_measured(w, t, &nodes)?;
    let mut dv_p1 = None;
    if let Some(opt) = study.optimal {
        for (key, sol) in [("p1", &opt.p1), ("p3", &opt.p3)] {
            check_grid(w, t, key, sol)?;
            let dv = log_solution(w, t, &nodes, key, sol)?;
            if key == "p1" {
                dv_p1 = Some(dv);
            }
        }
    }
    log_envelope(w, study, &nodes)?;
    log_track(w, t, &nodes, dv_p1.as_deref())?;
    w.log_static(
        "summary",
        &TextDocument::new(summary_markdown(study, dv_p1.as_deref()))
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

fn log_measured(w: &mut Writer<'_>, t: &LapTable, nodes: &Axis) -> Result<()> {
    let m = "measured";
    // Measured lines are drawn wider, so they stay visible under an optimum that follows them.
    w.series(
        "measured/speed",
        nodes,
        &t.v_mps,
        "v measured [m/s]",
        MEASURED,
        3.5,
    )?;
    w.series(
        "measured/a_lat",
        nodes,
        &t.a_lat_mps2,
        "a_lat measured [m/s²]",
        MEASURED,
        3.0,
    )?;
    w.series(
        "measured/a_p",
        nodes,
        &t.a_p_mps2,
        "a_p measured [m/s²]",
        MEASURED,
        3.0,
    )?;
    w.series(
        "measured/a_long",
        nodes,
        &t.a_long_mps2,
        "a_long measured [m/s²]",
        [150, 150, 150],
        1.0,
    )?;
    w.series(
        "measured/throttle",
        nodes,
        &t.throttle,
        "throttle [0..1]",
        MGUK,
        1.5,
    )?;
    if let Some(b) = &t.brake {
        w.series("measured/brake", nodes, b, "brake [0..1]", ENGINE, 1.5)?;
    }
    w.series(
        "measured/curvature",
        nodes,
        &t.gamma_1pm,
        "curvature γ [1/m]",
        MEASURED,
        1.5,
    )?;
    w.grip_state(&format!("{m}/grip_limited"), nodes, &t.grip_limited)
}

/// Logs one optimum and its differences to the measurement; returns Δv per node.
fn log_solution(
    w: &mut Writer<'_>,
    t: &LapTable,
    nodes: &Axis,
    key: &str,
    sol: &Solution,
) -> Result<Vec<f64>> {
    let (label, color) = problem_style(key);
    let states = Axis::states(t);
    w.series(
        &format!("{key}/speed"),
        nodes,
        &sol.v_mps,
        &format!("v {label} [m/s]"),
        color,
        2.0,
    )?;
    w.series(
        &format!("{key}/a_lat"),
        nodes,
        &sol.a_lat_mps2,
        &format!("a_lat {label} [m/s²]"),
        color,
        1.5,
    )?;
    w.series(
        &format!("{key}/a_p"),
        nodes,
        &sol.a_p_mps2,
        &format!("a_p {label} [m/s²]"),
        color,
        1.5,
    )?;
    for (part, values, what) in [
        ("a_p_pos", &sol.a_p_pos_mps2, "a_p⁺"),
        ("a_p_neg", &sol.a_p_neg_mps2, "a_p⁻"),
    ] {
        if let Some(v) = values {
            w.series(
                &format!("{key}/{part}"),
                nodes,
                v,
                &format!("{what} {label} [m/s²]"),
                shade(color, 0.6),
                1.0,
            )?;
        }
    }
    w.grip_state(&format!("{key}/grip_limited"), nodes, &sol.grip_limited)?;

    let dv: Vec<f64> = sol.v_mps.iter().zip(&t.v_mps).map(|(o, m)| o - m).collect();
    w.series(
        &format!("delta/{key}/dv"),
        nodes,
        &dv,
        &format!("Δv {label} − measured [m/s]"),
        color,
        2.0,
    )?;
    let dt = cumulative_dt(t.ds, &sol.v_mps, &t.v_mps);
    w.series(
        &format!("delta/{key}/dt"),
        &states,
        &dt,
        &format!("ΔT {label} − measured [s]"),
        color,
        2.0,
    )?;

    for (part, values, what, c) in [
        ("battery", &sol.batt_energy_j, "battery energy", color),
        (
            "fuel",
            &sol.fuel_energy_j,
            "fuel energy used",
            shade(color, 0.6),
        ),
    ] {
        if let Some(e) = values {
            let mj: Vec<f64> = e.iter().map(|j| j * 1e-6).collect();
            w.series(
                &format!("energy/{key}/{part}"),
                &states,
                &mj,
                &format!("{what} {label} [MJ]"),
                c,
                2.0,
            )?;
        }
    }
    let kw = |p: &[f64], sign: f64| p.iter().map(|w| sign * w * 1e-3).collect::<Vec<_>>();
    // The friction brakes (MW) go to their own plot, the power unit's split to another.
    let mut split: Vec<(&str, Vec<f64>, &str, [u8; 3])> =
        vec![("engine", kw(&sol.engine_power_w, 1.0), "engine", ENGINE)];
    if let Some(p) = &sol.mguk_power_w {
        split.push(("mguk", kw(p, 1.0), "MGU-K", MGUK));
    }
    if let Some(p) = &sol.mguh_power_w {
        split.push(("mguh", kw(p, 1.0), "MGU-H", MGUH));
    }
    split.push((
        "brakes",
        kw(&sol.brake_power_w, 1.0),
        "friction brakes (dissipated)",
        if key == "p3" {
            shade(BRAKES, 0.6)
        } else {
            BRAKES
        },
    ));
    for (part, values, what, c) in split {
        w.series(
            &format!("energy/{key}/power/{part}"),
            nodes,
            &values,
            &format!("{what} {label} [kW]"),
            c,
            1.5,
        )?;
    }
    Ok(dv)
}

/// ΔT(s_k) = Σ_{j<k} Δs·(1/v_opt,j − 1/v_meas,j) at the N+1 states: the Euler sums of the
/// lap times on the grid, so ΔT(s_N) is the difference of the Euler lap times.
pub fn cumulative_dt(ds: f64, v_opt: &[f64], v_meas: &[f64]) -> Vec<f64> {
    let mut dt = Vec::with_capacity(v_opt.len() + 1);
    let mut acc = 0.0;
    dt.push(acc);
    for (o, m) in v_opt.iter().zip(v_meas) {
        acc += ds / o - ds / m;
        dt.push(acc);
    }
    dt
}

/// `c` scaled towards black (f < 1) or white (f > 1).
fn shade(c: [u8; 3], f: f64) -> [u8; 3] {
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
fn speed_range(t: &LapTable) -> (f64, f64) {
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

/// The envelope at speed v as one closed curve in display coordinates (a_lat, −a_p): the
/// upper half-ellipse with r⁺, the lower with r⁻.
fn ellipse(env: &crate::envelope::Envelope, v: f64, n: usize) -> Vec<[f32; 2]> {
    let amax = env.a_lat_max(v).max(0.0);
    (0..=n)
        .map(|i| {
            let phi = 2.0 * PI * (i % n) as f64 / n as f64; // closes exactly
            let (s, c) = phi.sin_cos();
            let r = if s >= 0.0 { env.r_pos } else { env.r_neg };
            [(amax * c) as f32, (-(r * amax * s)) as f32]
        })
        .collect()
}

/// A few round speeds spanning [lo, hi] for the fitted half-ellipses.
fn envelope_speeds(lo: f64, hi: f64) -> Vec<f64> {
    let k = 5;
    let mut out: Vec<f64> = (0..k)
        .map(|i| {
            let v = lo + (hi - lo) * (i as f64 + 0.5) / k as f64;
            (v / 5.0).round() * 5.0
        })
        .filter(|v| *v > 0.0)
        .collect();
    out.dedup();
    out
}

fn log_envelope(w: &mut Writer<'_>, study: &Study<'_>, nodes: &Axis) -> Result<()> {
    let t = study.table;
    let env = &study.envelope.envelope;
    let (vlo, vhi) = speed_range(t);
    let scale = |v: f64| turbo((v - vlo) / (vhi - vlo));

    // The grip-limited samples, coloured by speed.
    let pts: Vec<[f32; 2]> = t
        .gl_samples
        .iter()
        .map(|p| [p.a_lat as f32, -p.a_p as f32])
        .collect();
    let cols: Vec<Color> = t.gl_samples.iter().map(|p| rgb(scale(p.v))).collect();
    w.log_static(
        "envelope/samples",
        &Points2D::new(pts)
            .with_colors(cols)
            .with_radii([Radius::new_ui_points(1.5)])
            .with_draw_order(10.0),
    )?;

    // The fitted half-ellipses at a few speeds, labelled at their tops.
    let gl_lo = t
        .gl_samples
        .iter()
        .map(|p| p.v)
        .fold(f64::INFINITY, f64::min);
    let gl_hi = t.gl_samples.iter().map(|p| p.v).fold(0.0, f64::max);
    let (slo, shi) = if gl_lo.is_finite() && gl_hi > gl_lo {
        (gl_lo, gl_hi)
    } else {
        (vlo, vhi)
    };
    let speeds = envelope_speeds(slo, shi);
    let strips: Vec<Vec<[f32; 2]>> = speeds.iter().map(|&v| ellipse(env, v, 144)).collect();
    let labels: Vec<String> = speeds.iter().map(|v| format!("{v:.0} m/s")).collect();
    let colors: Vec<Color> = speeds.iter().map(|&v| rgb(scale(v))).collect();
    // Labels on the braking side at 45°, where the curves are furthest apart.
    let (sin45, cos45) = (PI / 4.0).sin_cos();
    let tops: Vec<[f32; 2]> = speeds
        .iter()
        .map(|&v| {
            let amax = env.a_lat_max(v).max(0.0);
            [(amax * cos45) as f32, (env.r_neg * amax * sin45) as f32]
        })
        .collect();
    w.log_static(
        "envelope/fit",
        &LineStrips2D::new(strips)
            .with_colors(colors.clone())
            .with_radii([Radius::new_ui_points(1.5)])
            .with_draw_order(20.0),
    )?;
    w.log_static(
        "envelope/fit/labels",
        &Points2D::new(tops)
            .with_colors(colors)
            .with_labels(labels)
            .with_show_labels(true)
            .with_radii([Radius::new_ui_points(2.5)])
            .with_draw_order(21.0),
    )?;

    // Axes with ticks every 10 m/s².
    let extent = speeds
        .iter()
        .map(|&v| env.a_lat_max(v))
        .chain(t.gl_samples.iter().map(|p| p.a_lat.abs().max(p.a_p.abs())))
        .filter(|a| a.is_finite())
        .fold(10.0, f64::max);
    let lim = ((extent / 10.0).ceil() * 10.0).min(1000.0);
    let l = lim as f32;
    w.log_static(
        "envelope/axes",
        &LineStrips2D::new([vec![[-l, 0.0], [l, 0.0]], vec![[0.0, -l], [0.0, l]]])
            .with_colors([rgb(GRID)])
            .with_radii([Radius::new_ui_points(0.5)])
            .with_draw_order(0.0),
    )?;
    let mut ticks = Vec::new();
    let mut tick_labels = Vec::new();
    let steps = (lim / 10.0) as i32 - 1;
    for i in (-steps..=steps).filter(|i| *i != 0) {
        let a = 10.0 * i as f32;
        ticks.push([a, 0.0]);
        tick_labels.push(format!("{a:.0}"));
        ticks.push([0.0, -a]);
        tick_labels.push(format!("{a:.0}"));
    }
    ticks.push([l, 0.0]);
    tick_labels.push("a_lat [m/s²] →".to_string());
    ticks.push([0.0, -l]);
    tick_labels.push("↑ a_p [m/s²]".to_string());
    w.log_static(
        "envelope/axes/ticks",
        &Points2D::new(ticks)
            .with_labels(tick_labels)
            .with_show_labels(true)
            .with_colors([rgb(GRID)])
            .with_radii([Radius::new_ui_points(1.0)])
            .with_draw_order(1.0),
    )?;

    // What the car uses at the time cursor, and the envelope at the measured speed there.
    let meas: Vec<[f32; 2]> = t
        .a_lat_mps2
        .iter()
        .zip(&t.a_p_mps2)
        .map(|(x, y)| [*x as f32, -*y as f32])
        .collect();
    w.cursor("envelope/now/measured", nodes, &meas, MEASURED, 5.0)?;
    if let Some(opt) = study.optimal {
        for (key, sol) in [("p1", &opt.p1), ("p3", &opt.p3)] {
            let (_, color) = problem_style(key);
            let xy: Vec<[f32; 2]> = sol
                .a_lat_mps2
                .iter()
                .zip(&sol.a_p_mps2)
                .map(|(x, y)| [*x as f32, -*y as f32])
                .collect();
            w.cursor(&format!("envelope/now/{key}"), nodes, &xy, color, 4.0)?;
        }
    }
    w.log_static(
        "envelope/now/limit",
        &LineStrips2D::update_fields()
            .with_colors([rgb(shade(MEASURED, 0.8))])
            .with_radii([Radius::new_ui_points(1.0)])
            .with_draw_order(30.0),
    )?;
    let limits: Vec<Vec<[f32; 2]>> = t.v_mps.iter().map(|&v| ellipse(env, v, 72)).collect();
    let cols = LineStrips2D::new(limits)
        .columns_of_unit_batches()
        .map_err(|e| w.fail(e))?;
    w.send("envelope/now/limit", nodes, cols)
}

/// The track's centre line on the grid: x/y when logged, else integrated from γ (heading
/// θ = ∫γ ds, with the closure error spread linearly over the lap). Centred on its mean.
pub fn track_xy(t: &LapTable) -> Vec<[f64; 2]> {
    centre_line(t.ds, &t.gamma_1pm, t.x_m.as_deref(), t.y_m.as_deref())
}

/// [`track_xy`] from its parts: Δs, γ at the N nodes and the optional x/y.
fn centre_line(ds: f64, gamma: &[f64], x: Option<&[f64]>, y: Option<&[f64]>) -> Vec<[f64; 2]> {
    let n = gamma.len();
    let mut xy: Vec<[f64; 2]> = match (x, y) {
        (Some(x), Some(y)) if x.len() == n && y.len() == n => {
            x.iter().zip(y).map(|(x, y)| [*x, *y]).collect()
        }
        _ => {
            let mut out = Vec::with_capacity(n + 1);
            let (mut x, mut y, mut th) = (0.0, 0.0, 0.0);
            out.push([x, y]);
            for k in 0..n {
                let g = gamma[k];
                let g_next = gamma[(k + 1) % n];
                let mid = th + 0.25 * ds * (g + g_next);
                x += ds * mid.cos();
                y += ds * mid.sin();
                th += 0.5 * ds * (g + g_next);
                out.push([x, y]);
            }
            let [ex, ey] = out.get(n).copied().unwrap_or([0.0, 0.0]);
            (0..n)
                .map(|k| {
                    let f = k as f64 / n as f64;
                    [out[k][0] - f * ex, out[k][1] - f * ey]
                })
                .collect()
        }
    };
    let finite: Vec<&[f64; 2]> = xy
        .iter()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    if !finite.is_empty() {
        let m = finite.len() as f64;
        let cx = finite.iter().map(|p| p[0]).sum::<f64>() / m;
        let cy = finite.iter().map(|p| p[1]).sum::<f64>() / m;
        for p in &mut xy {
            p[0] -= cx;
            p[1] -= cy;
        }
    }
    xy
}

/// The colour-scale limit of Δv: the 95th percentile of |Δv|, at least 0.5 m/s.
fn dv_limit(dv: &[f64]) -> f64 {
    let mut a: Vec<f64> = dv
        .iter()
        .map(|d| d.abs())
        .filter(|d| d.is_finite())
        .collect();
    if a.is_empty() {
        return 0.5;
    }
    a.sort_by(f64::total_cmp);
    let k = ((a.len() as f64 - 1.0) * 0.95).round() as usize;
    a[k.min(a.len() - 1)].max(0.5)
}

fn log_track(w: &mut Writer<'_>, t: &LapTable, nodes: &Axis, dv: Option<&[f64]>) -> Result<()> {
    let xy = track_xy(t);
    let n = xy.len();
    let disp: Vec<[f32; 2]> = xy.iter().map(|p| [p[0] as f32, -p[1] as f32]).collect();
    let colors: Vec<Color> = match dv {
        Some(dv) => {
            let lim = dv_limit(dv);
            dv.iter().map(|d| rgb(diverging(*d, lim))).collect()
        }
        None => {
            let (lo, hi) = speed_range(t);
            t.v_mps
                .iter()
                .map(|v| rgb(turbo((v - lo) / (hi - lo))))
                .collect()
        }
    };
    // One segment per node, node k to node k+1 (closing the lap), in node k's colour.
    let segments: Vec<Vec<[f32; 2]>> = (0..n).map(|k| vec![disp[k], disp[(k + 1) % n]]).collect();
    let entity = if dv.is_some() {
        "track/dv_p1"
    } else {
        "track/speed"
    };
    w.log_static(
        entity,
        &LineStrips2D::new(segments)
            .with_colors(colors)
            .with_radii([Radius::new_ui_points(3.0)])
            .with_draw_order(10.0),
    )?;
    // Start/finish and the largest Δv of each sign; marks closer than ~60 m share a label.
    let mut marks: Vec<(usize, String)> = vec![(0, "start/finish".to_string())];
    if let Some(dv) = dv {
        let best = (0..dv.len()).max_by(|a, b| dv[*a].total_cmp(&dv[*b]));
        let worst = (0..dv.len()).min_by(|a, b| dv[*a].total_cmp(&dv[*b]));
        for k in [best, worst].into_iter().flatten() {
            let text = format!("Δv {:+.1} m/s at {:.0} m", dv[k], t.s_m[k]);
            let near = |j: usize| {
                let d = k.abs_diff(j);
                (d.min(n - d) as f64) * t.ds < 60.0
            };
            match marks.iter_mut().find(|(j, _)| near(*j)) {
                Some((_, label)) => *label = format!("{label}; {text}"),
                None => marks.push((k, text)),
            }
        }
    }
    let (idx, labels): (Vec<usize>, Vec<String>) = marks.into_iter().unzip();
    let marks: Vec<[f32; 2]> = idx.iter().map(|&k| disp[k]).collect();
    w.log_static(
        "track/marks",
        &Points2D::new(marks)
            .with_labels(labels)
            .with_show_labels(true)
            .with_colors([rgb(MEASURED)])
            .with_radii([Radius::new_ui_points(3.0)])
            .with_draw_order(20.0),
    )?;
    w.cursor("track/car", nodes, &disp, MEASURED, 6.0)
}

fn summary_markdown(study: &Study<'_>, dv_p1: Option<&[f64]>) -> String {
    let t = study.table;
    let e = &study.envelope.envelope;
    let mut s = format!(
        "# {}\n\nMeasured lap: {:.1} m, {} nodes at Δs = {:.4} m; {:.3} s clock, {:.3} s Euler sum.\n\n",
        study.input.display(),
        t.lap_length_m,
        t.n(),
        t.ds,
        t.clock_time_s,
        t.euler_time_s
    );
    if let Some(opt) = study.optimal {
        s.push_str("| | lap time [s] | vs measured (Euler) |\n|---|---|---|\n");
        for (name, sol) in [("P1", &opt.p1), ("P3", &opt.p3)] {
            s.push_str(&format!(
                "| {name} | {:.3} | {:+.3} s ({:+.2} %) |\n",
                sol.lap_time_s,
                sol.lap_time_s - t.euler_time_s,
                100.0 * (sol.lap_time_s / t.euler_time_s - 1.0)
            ));
        }
        s.push('\n');
    } else {
        s.push_str("Problems 1 and 3 were not solved (`--no-solve`).\n\n");
    }
    s.push_str(&format!(
        "Envelope ({}): a_lat,max(v) = {:.4e}·v² + {:.4e}·v + {:.4} m/s², r⁺ = {:.4}, r⁻ = {:.4}, κ = {:.4}.\n\n",
        study.envelope.source, e.c1, e.c2, e.c3, e.r_pos, e.r_neg, study.envelope.kappa
    ));
    let (lo, hi) = speed_range(t);
    s.push_str(&format!(
        "**g-g diagram**: grip-limited samples coloured by speed (turbo, {lo:.0} m/s blue → {hi:.0} m/s red), fitted envelope at the labelled speeds; the markers follow the time cursor (white measured, orange P1, blue P3) with the envelope at the measured speed there. Screen y is −a_p: acceleration up, braking down.\n\n"
    ));
    match dv_p1 {
        Some(dv) => s.push_str(&format!(
            "**Track map**: coloured by Δv = v_P1 − v_measured (blue −{0:.1} m/s, grey 0, red +{0:.1} m/s: where P1 is faster); the white marker follows the time cursor.\n",
            dv_limit(dv)
        )),
        None => s.push_str(&format!(
            "**Track map**: coloured by measured speed (turbo, {lo:.0} → {hi:.0} m/s); the white marker follows the time cursor.\n"
        )),
    }
    s
}

/// Entities of `wanted` that were logged, as blueprint queries.
fn present(logged: &[String], wanted: &[&str]) -> Vec<String> {
    wanted
        .iter()
        .filter(|w| logged.iter().any(|l| l == *w))
        .map(|w| format!("/{w}"))
        .collect()
}

/// The default layout: time series on the left (speed, Δv, ΔT, grip-limited lanes, then
/// tabs of accelerations, power split, energy and driver inputs), the g-g diagram, the
/// track map and the summary on the right; distance is the default timeline.
fn blueprint(logged: &[String], solved: bool) -> (Blueprint, Vec<String>) {
    let plots = std::cell::RefCell::new(Vec::new());
    let ts = |title: &str, wanted: &[&str]| -> Option<ContainerLike> {
        let c = present(logged, wanted);
        if c.is_empty() {
            return None;
        }
        let view: ContainerLike = TimeSeriesView::new(title).with_contents(c).into();
        if let ContainerLike::View(v) = &view {
            plots.borrow_mut().push(v.blueprint_path().to_string());
        }
        Some(view)
    };
    let mut left: Vec<(ContainerLike, f32)> = Vec::new();
    if let Some(v) = ts("Speed [m/s]", &["measured/speed", "p1/speed", "p3/speed"]) {
        left.push((v, 2.6));
    }
    if solved {
        let mut row = Vec::new();
        row.extend(ts(
            "Δv = v_opt − v_measured [m/s]",
            &["delta/p1/dv", "delta/p3/dv"],
        ));
        row.extend(ts(
            "Cumulative ΔT = t_opt − t_measured [s]",
            &["delta/p1/dt", "delta/p3/dt"],
        ));
        if !row.is_empty() {
            left.push((Horizontal::new(row).into(), 2.0));
        }
    }
    let lanes = present(
        logged,
        &[
            "measured/grip_limited",
            "p1/grip_limited",
            "p3/grip_limited",
        ],
    );
    if !lanes.is_empty() {
        left.push((
            StateTimelineView::new("Grip-limited")
                .with_contents(lanes)
                .into(),
            1.6,
        ));
    }
    // Energy management first (the point of Problems 1 and 3), then the accelerations.
    let mut tabs: Vec<ContainerLike> = Vec::new();
    for (key, label) in [("p1", "P1"), ("p3", "P3")] {
        let parts = ["engine", "mguk", "mguh"].map(|p| format!("energy/{key}/power/{p}"));
        let refs: Vec<&str> = parts.iter().map(String::as_str).collect();
        tabs.extend(ts(&format!("Power split {label} [kW]"), &refs));
    }
    tabs.extend(ts(
        "Battery energy [MJ]",
        &["energy/p1/battery", "energy/p3/battery"],
    ));
    tabs.extend(ts(
        "Fuel energy used [MJ]",
        &["energy/p1/fuel", "energy/p3/fuel"],
    ));
    tabs.extend(ts(
        "Friction brakes [kW]",
        &["energy/p1/power/brakes", "energy/p3/power/brakes"],
    ));
    tabs.extend(ts(
        "Lateral acceleration [m/s²]",
        &["measured/a_lat", "p1/a_lat", "p3/a_lat"],
    ));
    tabs.extend(ts(
        "Propulsive acceleration [m/s²]",
        &[
            "measured/a_p",
            "measured/a_long",
            "p1/a_p",
            "p3/a_p",
            "p1/a_p_pos",
            "p1/a_p_neg",
        ],
    ));
    tabs.extend(ts(
        "Driver inputs",
        &["measured/throttle", "measured/brake"],
    ));
    tabs.extend(ts("Curvature [1/m]", &["measured/curvature"]));
    if !tabs.is_empty() {
        left.push((Tabs::new(tabs).into(), 3.0));
    }
    let (views, shares): (Vec<ContainerLike>, Vec<f32>) = left.into_iter().unzip();
    let left = Vertical::new(views).with_row_shares(shares);

    let track_title = if solved {
        "Track map (colour: Δv of P1)"
    } else {
        "Track map (colour: speed)"
    };
    let right = Vertical::new([
        Spatial2DView::new("g-g diagram (a_lat →, a_p ↑)")
            .with_origin("/envelope")
            .into(),
        Spatial2DView::new(track_title).with_origin("/track").into(),
        TextDocumentView::new("Summary")
            .with_origin("/summary")
            .into(),
    ])
    .with_row_shares([4.0, 4.0, 2.4]);

    let layout =
        Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([3.0, 2.0]))
            .with_auto_views(false)
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_state(PanelState::Collapsed)
                    .with_timeline(DISTANCE_TIMELINE)
                    .with_play_state(PlayState::Paused),
            );
    (layout, plots.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cumulative_dt_ends_at_the_lap_time_difference() {
        let v_meas = [50.0, 60.0, 40.0];
        let v_opt = [55.0, 60.0, 44.0];
        let dt = cumulative_dt(5.0, &v_opt, &v_meas);
        assert_eq!(dt.len(), 4);
        assert_eq!(dt[0], 0.0);
        let t_opt: f64 = v_opt.iter().map(|v| 5.0 / v).sum();
        let t_meas: f64 = v_meas.iter().map(|v| 5.0 / v).sum();
        assert!((dt[3] - (t_opt - t_meas)).abs() < 1e-12);
        assert!(dt[1] < 0.0 && (dt[2] - dt[1]).abs() < 1e-15);
    }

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

    #[test]
    fn ellipse_has_the_half_axes_of_the_envelope() {
        let env = crate::envelope::Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 20.0,
            r_pos: 0.5,
            r_neg: 1.0,
        };
        let e = ellipse(&env, 50.0, 144);
        let (xmin, xmax) = e
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
        let (ymin, ymax) = e
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
        assert!((xmax - 20.0).abs() < 1e-4 && (xmin + 20.0).abs() < 1e-4);
        // Screen y = −a_p: acceleration (r⁺ = 0.5) up to −10, braking (r⁻ = 1) down to +20.
        assert!((ymin + 10.0).abs() < 1e-3 && (ymax - 20.0).abs() < 1e-3);
        assert_eq!(e.first(), e.last());
    }

    #[test]
    fn centre_line_from_curvature_closes_a_circle() {
        // A circle of radius 100 m on 400 nodes: γ = 1/100, Δs = 2π·100/400.
        let n = 400;
        let ds = 2.0 * PI * 100.0 / n as f64;
        let xy = centre_line(ds, &vec![0.01; n], None, None);
        assert_eq!(xy.len(), n);
        for p in &xy {
            let r = p[0].hypot(p[1]);
            assert!((r - 100.0).abs() < 0.05, "radius {r}");
        }
        // Given x/y win, centred on their mean.
        let x = [10.0, 12.0, 14.0];
        let y = [1.0, 2.0, 3.0];
        let xy = centre_line(1.0, &[0.0; 3], Some(&x), Some(&y));
        assert_eq!(xy, vec![[-2.0, -1.0], [0.0, 0.0], [2.0, 1.0]]);
    }

    #[test]
    fn speeds_for_the_envelope_are_round_and_inside() {
        let v = envelope_speeds(22.0, 88.0);
        assert_eq!(v.len(), 5);
        assert!(v
            .iter()
            .all(|v| *v % 5.0 == 0.0 && *v >= 20.0 && *v <= 90.0));
        assert!(v.windows(2).all(|w| w[0] < w[1]));
    }
}
