//! Rendering for people and machines: the text each subcommand prints, and its JSON. The
//! library returns data; only this module formats it. Writes to stdout tolerate a closed
//! pipe (`| head`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use lapmcap::envelope::EnvelopeChoice;
use lapmcap::lap::{LapInfo, LapTiming};
use lapmcap::logger::{BuiltinMap, ConvertReport, Crossing};
use lapmcap::outputs::Ingested;
use lapmcap::sim::write::Layout;
use lapmcap::sim::{Session, SimTrack};
use lapmcap::study::{InspectReport, MeasuredReport, Optimal};
use lapmcap::vehicle::identify::Identified;

pub use crate::render_envelope::{fit_text, identify_text};
use crate::render_envelope::{render_envelope, render_identified};
use lapmcap::vehicle::Vehicle;
use lapmcap::{Error, Result};

/// Writes to stdout; a closed pipe (e.g. `| head`) is not an error.
pub fn emit(s: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(s.as_bytes()).and_then(|_| out.flush());
}

/// Pretty JSON with a final newline.
pub fn to_json<T: Serialize>(v: &T) -> Result<String> {
    serde_json::to_string_pretty(v)
        .map(|s| s + "\n")
        .map_err(|e| Error::model("report", format!("not encodable as JSON: {e}")))
}

/// The JSON of `ingest --json`.
#[derive(Serialize)]
pub struct IngestReport<'a> {
    measured: MeasuredReport,
    envelope: &'a EnvelopeChoice,
    identified_vehicle: Option<&'a Identified>,
    optimal: Option<&'a Optimal>,
    outputs: &'a [PathBuf],
    /// Wall time of each stage [s].
    timings_s: &'a [(String, f64)],
}

impl<'a> IngestReport<'a> {
    /// The report of an ingest.
    pub fn of(done: &'a Ingested) -> IngestReport<'a> {
        IngestReport {
            measured: done.study.measured_report(),
            envelope: &done.study.envelope,
            identified_vehicle: done.study.identified.as_ref(),
            optimal: done.study.optimal.as_ref(),
            outputs: &done.outputs.outputs,
            timings_s: &done.study.timings.stages,
        }
    }
}

/// The text of `ingest`.
pub fn ingest_text(done: &Ingested) -> String {
    let report = IngestReport::of(done);
    let mut o = render_measured(&report.measured, done.outputs.table.as_deref());
    if let Some(id) = &done.study.identified {
        render_identified(&mut o, id);
    }
    render_envelope(&mut o, report.envelope);
    if let Some(opt) = &report.optimal {
        render_optimal(&mut o, report.measured.measured_euler_time_s, opt);
    }
    if let Some(d) = done.outputs.evidence.first().and_then(|p| p.parent()) {
        let _ = writeln!(o, "evidence {}", d.display());
    }
    for p in report.outputs {
        let _ = writeln!(o, "wrote    {}", p.display());
    }
    let total: f64 = report.timings_s.iter().map(|(_, t)| t).sum();
    let parts: Vec<String> = report
        .timings_s
        .iter()
        .map(|(n, t)| format!("{n} {t:.3}"))
        .collect();
    let _ = writeln!(o, "timing   {total:.3} s: {}", parts.join(", "));
    o
}

fn render_optimal(o: &mut String, measured: f64, opt: &Optimal) {
    for (name, s) in [("p1", &opt.p1), ("p3", &opt.p3)] {
        let _ = writeln!(
            o,
            "{name}       {:.3} s ({:+.3} s, {:+.2} % vs measured): {} in {} iterations, {:.3} s build + {:.3} s solve, max gap {:.1e}{}",
            s.lap_time_s,
            s.lap_time_s - measured,
            100.0 * (s.lap_time_s / measured - 1.0),
            s.solver.status,
            s.solver.iterations,
            s.solver.build_time_s,
            s.solver.solve_time_s,
            s.solver.max_relaxation_gap,
            if s.second_stage_trigger.is_empty() {
                String::new()
            } else {
                format!("; stage 2 ({})", s.second_stage_trigger.join(", "))
            }
        );
    }
}

fn render_timing(o: &mut String, t: &LapTiming) {
    let source = serde_json::to_value(t.source)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    let line = t
        .line
        .map(|l| {
            format!(
                ", line through ({:.1}, {:.1}) m heading {:.1}°",
                l.x_m, l.y_m, l.heading_deg
            )
        })
        .unwrap_or_default();
    let _ = writeln!(
        o,
        "laps     {} crossings, timing: {source}{line}{}",
        t.crossings.len(),
        t.note
            .as_ref()
            .map(|n| format!(" ({n})"))
            .unwrap_or_default()
    );
}

fn render_laps(out: &mut String, laps: &[LapInfo]) {
    let _ = writeln!(
        out,
        "  {:>4}  {:<10} {:>10} {:>10}  complete",
        "lap", "kind", "time [s]", "length [m]"
    );
    for l in laps {
        let kind = serde_json::to_value(l.kind)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  {:>4}  {:<10} {:>10.3} {:>10.1}  {}",
            l.number,
            kind,
            l.time_s,
            l.length_m,
            if l.complete { "yes" } else { "no" }
        );
    }
    for l in laps {
        for r in &l.refusals {
            let _ = writeln!(out, "  lap {} refused: {r}", l.number);
        }
        for r in &l.repairs {
            let _ = writeln!(out, "  lap {} repaired: {r}", l.number);
        }
    }
}

fn render_measured(r: &MeasuredReport, table: Option<&Path>) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "input    {} (map: {}, vehicle: {})",
        r.input.display(),
        r.map,
        r.vehicle
    );
    let _ = writeln!(
        o,
        "read     {} messages, {} ({} chunks read, {} skipped); time base: {}",
        r.read.messages_seen,
        if r.read.indexed { "indexed" } else { "linear" },
        r.read.chunks_read,
        r.read.chunks_skipped,
        r.time_base
    );
    render_timing(&mut o, &r.timing);
    render_laps(&mut o, &r.laps);
    for w in &r.warnings {
        let _ = writeln!(o, "warning  {w}");
    }
    let _ = writeln!(o, "lap      {} selected", r.lap);
    let _ = writeln!(
        o,
        "length   {:.2} m, {} nodes at Δs = {:.4} m",
        r.lap_length_m, r.nodes, r.ds_m
    );
    let _ = writeln!(
        o,
        "time     {:.3} s clock, {:.3} s Euler sum on the grid",
        r.measured_clock_time_s, r.measured_euler_time_s
    );
    let c = &r.curvature;
    let _ = writeln!(
        o,
        "gamma    source {} ({}), smoothing σ = {} m, floor {} m/s ({} samples below), RMS {:.3e} 1/m{}\nsmooth   {}",
        c.source,
        c.choice,
        c.smoothing_m,
        c.min_speed_mps,
        c.excluded_samples,
        c.rms_1pm,
        if c.heading_scale != 1.0 {
            format!(", scaled by {:.4} to close the lap", c.heading_scale)
        } else {
            String::new()
        },
        c.smoothing
    );
    for h in &c.closures {
        let _ = writeln!(
            o,
            "heading  {:<9} ∫γ ds = {:+8.1}°, {:+.2} % from {} turn(s)",
            h.source.to_string(),
            h.heading_change_deg,
            100.0 * h.closure_error,
            h.turns
        );
    }
    if let Some(a) = r.lap_consistency.alat_yaw_sign_agreement {
        let _ = writeln!(
            o,
            "signs    a_lat and v·yaw_rate agree in sign in {:.1} % of the lap's cornering samples",
            100.0 * a
        );
    }
    let _ = writeln!(
        o,
        "g-g      lateral: {}; longitudinal: {} ({})",
        r.gl_lateral, r.accel_long.source, r.accel_long.choice
    );
    let _ = writeln!(
        o,
        "grip     {} of {} nodes grip-limited; {}",
        r.grip_limited_nodes,
        r.nodes,
        r.grip.summary()
    );
    if let Some(t) = table {
        let _ = writeln!(o, "table    {}", t.display());
    }
    o
}

/// The text of `inspect`.
pub fn inspect_text(r: &InspectReport) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "file     {}", r.input.display());
    let _ = writeln!(o, "channels {}", r.channels.len());
    let _ = writeln!(
        o,
        "  {:>3}  {:<24} {:<28} {:<10} {:<11} {:>8} {:>9}",
        "id", "topic", "schema", "schema enc", "message enc", "messages", "rate [Hz]"
    );
    for c in &r.channels {
        let _ = writeln!(
            o,
            "  {:>3}  {:<24} {:<28} {:<10} {:<11} {:>8} {:>9}",
            c.id,
            c.topic,
            c.schema_name.as_deref().unwrap_or("-"),
            c.schema_encoding.as_deref().unwrap_or("-"),
            c.message_encoding,
            c.message_count,
            c.rate_hz.map(fmt_rate).unwrap_or_else(|| "-".into())
        );
    }
    if let Some(c) = &r.converted {
        let _ = writeln!(
            o,
            "logger   {} file, converted in memory: {} channels",
            c.format.name(),
            c.channels.len()
        );
        let _ = writeln!(
            o,
            "  {:<28} {:<10} {:>9}  topic:field",
            "channel", "unit", "rate [Hz]"
        );
        for ch in &c.channels {
            let _ = writeln!(
                o,
                "  {:<28} {:<10} {:>9}  {}:{}",
                ch.name,
                if ch.unit.is_empty() { "-" } else { &ch.unit },
                fmt_rate(ch.rate_hz),
                ch.topic,
                ch.field
            );
        }
        for n in &c.notes {
            let _ = writeln!(o, "  note   {n}");
        }
        render_crossings(&mut o, &c.crossings);
    }
    let _ = writeln!(o, "map      {}", r.map);
    if let Some(b) = &r.builtin_map {
        render_builtin(&mut o, b);
    }
    match (&r.telemetry, &r.telemetry_error) {
        (Some(t), _) => {
            let _ = writeln!(o, "signals  (time base: {})", t.time_base);
            for s in &t.signals {
                let _ = writeln!(
                    o,
                    "  {:<11} {:<44} {:>7} samples{}{}",
                    s.signal.key(),
                    format!("{}:{}", s.topic, s.field),
                    s.samples,
                    s.rate_hz
                        .map(|r| format!(" at {} Hz", fmt_rate(r)))
                        .unwrap_or_default(),
                    if s.missing > 0 {
                        format!(", {} messages without it", s.missing)
                    } else {
                        String::new()
                    }
                );
            }
            for d in &t.derived {
                let _ = writeln!(o, "  {:<11} {}", d.signal.key(), d.how);
            }
            if let Some(g) = &t.gps {
                let _ = writeln!(
                    o,
                    "gps      {}{}",
                    g.describe(),
                    if g.slow() {
                        ": too slow to resolve the corners, no curvature is taken from it while a gyro or an accelerometer gives one"
                    } else {
                        ""
                    }
                );
            }
            for r in &t.repairs {
                let _ = writeln!(o, "repair   {r}");
            }
            render_timing(&mut o, &t.timing);
            render_laps(&mut o, &t.laps);
            for n in &t.notes {
                let _ = writeln!(o, "note     {n}");
            }
            for f in &t.findings {
                let _ = writeln!(o, "check    {f}");
            }
        }
        (None, Some(e)) => {
            let _ = writeln!(o, "telemetry none: {e}");
            let _ = writeln!(o, "suggested map (candidates by name and type):");
            for line in r.suggested_map.lines() {
                let _ = writeln!(o, "  {line}");
            }
        }
        _ => {}
    }
    o
}

/// A rate with a precision that suits it (beacons publish well below 1 Hz).
fn fmt_rate(r: f64) -> String {
    if r >= 10.0 {
        format!("{r:.1}")
    } else {
        format!("{r:.3}")
    }
}

/// The text of `simulate`.
pub fn simulate_text(
    output: &Path,
    session: &Session,
    layout: Layout,
    vehicle: &Vehicle,
    track: &SimTrack,
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "wrote {} ({} samples, {} layout): {} on {} ({:.1} m)",
        output.display(),
        session.samples.len(),
        layout,
        vehicle.name,
        track.name,
        track.length_m
    );
    for l in &session.truth.laps {
        let _ = writeln!(
            o,
            "  lap {:>2}  κ = {:.4}  {}",
            l.number,
            l.kappa,
            l.lap_time_s
                .map(|t| format!("{t:.3} s"))
                .unwrap_or_else(|| "partial".into())
        );
    }
    o
}

/// The text of `convert`.
pub fn convert_text(input: &Path, output: &Path, r: &ConvertReport) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "converted {} ({}) into {}: {} channels in {} topics, {} messages",
        input.display(),
        r.format.name(),
        output.display(),
        r.channels.len(),
        r.topics.len(),
        r.messages
    );
    for (topic, rate) in &r.topics {
        let n = r.channels.iter().filter(|c| &c.topic == topic).count();
        let _ = writeln!(o, "  {topic:<24} {:>8} Hz  {n} channels", fmt_rate(*rate));
    }
    let _ = writeln!(o, "metadata  {}", r.metadata.join(", "));
    render_crossings(&mut o, &r.crossings);
    for n in &r.notes {
        let _ = writeln!(o, "note      {n}");
    }
    o
}

fn render_crossings(o: &mut String, crossings: &[Crossing]) {
    if crossings.is_empty() {
        let _ = writeln!(o, "laps      no lap timing in the file");
        return;
    }
    let _ = writeln!(
        o,
        "laps      {} crossings of the line (logger timing)",
        crossings.len()
    );
    for c in crossings {
        let source = serde_json::to_value(c.source)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "  lap {:>3} starts at {:>9.3} s ({source}){}",
            c.lap,
            c.t_s,
            c.logged_lap_time_s
                .map(|t| format!(", logger's time of the lap before: {t:.3} s"))
                .unwrap_or_default()
        );
    }
}

fn render_builtin(o: &mut String, b: &BuiltinMap) {
    for f in &b.fed_by {
        let _ = writeln!(
            o,
            "  {:<11} ← {:<24} [{}] {}:{}{}",
            f.signal.key(),
            f.channel,
            if f.unit.is_empty() { "-" } else { &f.unit },
            f.topic,
            f.field,
            if f.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", f.note)
            }
        );
    }
    for (s, why) in &b.missing {
        let _ = writeln!(o, "  {:<11} not found: {why}", s.key());
    }
    if !b.axes.is_empty() {
        let _ = writeln!(o, "IMU axes against the GPS path and the speed:");
        for a in &b.axes {
            let _ = writeln!(o, "  {}", a.text);
        }
    }
}

/// The text of `sweep`: one line per point, then the paths taken and what was written.
pub fn sweep_text(r: &lapmcap::study::SweepReport, written: &[&Path]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "sweep    {} points on {} ({} nodes, ds {:.3} m, lap {:.0} m), vehicle {}, envelope {}",
        r.points.len(),
        r.input,
        r.n_nodes,
        r.ds_m,
        r.lap_length_m,
        r.vehicle,
        r.envelope_source
    );
    let _ = writeln!(
        o,
        "{:>8} {:>8} {:>6} {:>7} {:>10} {:>10} {:>10}  {:<12} {:<5} path",
        "fuel MJ", "batt MJ", "kappa", "mass kg", "T [s]", "dT/dEf", "dT/dEb", "status", "tight"
    );
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    for p in &r.points {
        let _ = writeln!(
            o,
            "{:>8.3} {:>8.3} {:>6.3} {:>7.1} {:>10} {:>10} {:>10}  {:<12} {:<5} {}{}",
            p.fuel_mj,
            p.battery_delta_mj,
            p.kappa,
            p.mass_kg,
            opt(p.lap_time_s, 4),
            opt(p.dt_dfuel_s_per_mj, 4),
            opt(p.dt_dbattery_s_per_mj, 4),
            p.status,
            p.tight,
            p.path,
            p.error.as_ref().map_or(String::new(), |e| format!(": {e}"))
        );
    }
    let _ = writeln!(
        o,
        "solved   {} with the persistent solver, {} by the full path, {} failed; {} workers, {:.2} s",
        r.paths.persistent, r.paths.full, r.paths.failed, r.workers, r.wall_s
    );
    for p in written {
        let _ = writeln!(o, "wrote    {}", p.display());
    }
    o
}

/// The text of `plan`: the race, one line per lap, the race times and the fuel-mass
/// figure with the tyre-load note, then what was written.
pub fn plan_text(r: &lapmcap::study::PlanReport, written: &[&Path]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "plan     {} laps on {} ({} nodes, ds {:.3} m, lap {:.0} m), vehicle {}, envelope {}",
        r.race_laps, r.input, r.n_nodes, r.ds_m, r.lap_length_m, r.vehicle, r.envelope_source
    );
    let _ = writeln!(
        o,
        "race     fuel {:.3} MJ, battery {:.3} MJ at the start, >= {:.3} MJ at the finish; fuel mass {} (LHV {:.1} MJ/kg, {}); kappa {:.4} to {:.4}, grip per kg {}",
        r.fuel_total_mj,
        r.battery_start_mj,
        r.battery_end_min_mj,
        if r.fuel_mass { "on" } else { "off" },
        r.fuel_lhv_mj_per_kg,
        r.fuel_lhv_source,
        r.kappa_first,
        r.kappa_last,
        r.grip_per_kg
    );
    let _ = writeln!(
        o,
        "{:>4} {:>9} {:>9} {:>9} {:>8} {:>7} {:>10} {:>9} {:>9} {:>9} {:>9}  binding",
        "lap",
        "fuel MJ",
        "dEb MJ",
        "Eb end",
        "mass kg",
        "kappa",
        "T [s]",
        "dT/dEf",
        "dT/dEb",
        "fuel val",
        "batt val"
    );
    for l in &r.laps {
        let _ = writeln!(
            o,
            "{:>4} {:>9.3} {:>9.3} {:>9.3} {:>8.2} {:>7.4} {:>10.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4}  {}",
            l.lap,
            l.fuel_mj,
            l.battery_delta_mj,
            l.battery_end_mj,
            l.mass_kg,
            l.kappa,
            l.lap_time_s,
            l.dt_dfuel_s_per_mj,
            l.dt_dbattery_s_per_mj,
            l.fuel_value_s_per_mj,
            l.battery_value_s_per_mj,
            if l.binding.is_empty() { "-".to_string() } else { l.binding.join(",") }
        );
    }
    let _ = writeln!(o, "time     race {:.4} s", r.race_time_s);
    match (r.equal_split_race_time_s, r.gain_over_equal_split_s) {
        (Some(e), Some(g)) => {
            let _ = writeln!(o, "         equal split {e:.4} s: the plan gains {g:.4} s");
        }
        _ => {
            let _ = writeln!(o, "         equal split infeasible");
        }
    }
    if let Some(m) = &r.monolithic {
        let _ = writeln!(
            o,
            "         monolithic {:.4} s (one SOCP, {} variables): plan - monolithic = {:.2e} s ({:.2e} of the race)",
            m.race_time_s, m.solution.n_variables, m.difference_s, m.difference_rel
        );
    }
    let _ = writeln!(
        o,
        "mass     fuel-mass sensitivity {:.5} s/kg/lap ({}){}",
        r.fuel_mass_s_per_kg_lap,
        r.fuel_mass_method,
        if r.grip_per_kg > 0.0 {
            format!(
                "; {:.5} s/kg/lap with the grip loss per kg",
                r.fuel_mass_with_grip_s_per_kg_lap
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(o, "note     {}", r.tyre_load_note);
    let _ = writeln!(
        o,
        "solved   {} lap solves ({} on the persistent solvers), {} iterations, {}: {}; {} workers, {:.2} s",
        r.lap_solves,
        r.persistent_solves,
        r.iterations.len(),
        if r.converged { "converged" } else { "NOT converged" },
        r.stop,
        r.workers,
        r.wall_s
    );
    for p in written {
        let _ = writeln!(o, "wrote    {}", p.display());
    }
    o
}

/// The text of `batch`: one line per session that failed or was studied, then the count.
pub fn batch_text(r: &lapmcap::batch::BatchReport) -> String {
    use lapmcap::batch::Status;
    let mut o = String::new();
    for s in &r.sessions {
        let what = match s.status {
            Status::Studied => format!("studied  {} of {} laps", s.laps_studied, s.laps),
            Status::Skipped => "up to date".to_string(),
            Status::Failed => "FAILED".to_string(),
            Status::SkippedFailed => "up to date, FAILED".to_string(),
        };
        let _ = write!(
            o,
            "{:<40} {}/{}: {what}",
            s.input.display(),
            s.event,
            s.session
        );
        if let Some(e) = &s.error {
            let _ = write!(o, ": {e}");
        }
        o.push('\n');
    }
    let _ = writeln!(
        o,
        "batch    shard {} ({} of {} sessions): {} studied, {} up to date, {} failed; {} laps in {:.1} s → {}",
        r.shard,
        r.shard_entries,
        r.entries,
        r.studied,
        r.skipped,
        r.failed,
        r.laps_studied,
        r.wall_s,
        r.out_dir.display()
    );
    o
}

/// The text of `report --sweep SWEEP.json` without a LAP.
pub fn sweep_report_text(r: &lapmcap::report::sweep::SweepReportWritten) -> String {
    let mut o = String::new();
    for f in &r.figures {
        let _ = writeln!(
            o,
            "figure {:14} {}×{}  {}",
            f.name, f.width, f.height, f.title
        );
    }
    let _ = writeln!(
        o,
        "table  {} points of {} ({} failed)",
        r.points,
        r.sweep.display(),
        r.failed
    );
    let _ = writeln!(o, "wrote  {}", r.index.display());
    o
}

/// The text of `report --plan PLAN.json` without a LAP.
pub fn plan_report_text(r: &lapmcap::report::plan::PlanReportWritten) -> String {
    let mut o = String::new();
    for f in &r.figures {
        let _ = writeln!(
            o,
            "figure {:14} {}×{}  {}",
            f.name, f.width, f.height, f.title
        );
    }
    let _ = writeln!(
        o,
        "table  {} laps of {} (race {:.4} s)",
        r.laps,
        r.plan.display(),
        r.race_time_s
    );
    if let Some(s) = &r.sweep {
        let _ = writeln!(o, "table  the points of {}", s.display());
    }
    let _ = writeln!(o, "wrote  {}", r.index.display());
    o
}
