//! The subcommands: each loads its inputs, calls the library, and renders a human report
//! on stdout (or JSON with `--json`). Progress goes to stderr through indicatif and is
//! hidden in JSON/quiet mode and when stderr is not a terminal.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use lapmcap::curvature::CurvatureOptions;
use lapmcap::envelope::{fit_evidence, EvidenceOptions};
use lapmcap::grip::GripOptions;
use lapmcap::ingest::{reader, ChannelMap};
use lapmcap::outputs::mcap::write_lapmcap;
use lapmcap::outputs::summary::{summary, write_summary};
use lapmcap::outputs::{output_path, rrd::write_rrd, Study};
use lapmcap::pipeline::{
    choose_envelope, solve_lap, EnvelopeChoice, MeasuredReport, Optimal, Session,
};
use lapmcap::sim::{self, SimOptions, SimTrack};
use lapmcap::table::TableOptions;
use lapmcap::vehicle::Vehicle;
use lapmcap::{Error, Result};

use crate::cli::{
    Cli, Command, IngestArgs, InspectArgs, ProblemArg, ReadArgs, SimulateArgs, SolveArgs,
};

/// Runs one command; returns the exit code on success.
pub fn run(cli: Cli) -> Result<u8> {
    match cli.command {
        Command::Ingest(a) => ingest(a),
        Command::Inspect(a) => inspect(a),
        Command::Fit(a) => {
            emit(&lapmcap::envelope::run_fit_command(&a.csv, a.json)?);
            Ok(0)
        }
        Command::Solve(a) => solve(a),
        Command::Simulate(a) => simulate(a),
    }
}

fn solve(a: SolveArgs) -> Result<u8> {
    let cmd = lapmcap::ocp::SolveCommand {
        curvature: a.curvature,
        ds: a.ds,
        vehicle: a.vehicle,
        envelope: a.envelope,
        problem: match a.problem {
            ProblemArg::P1 => lapmcap::ocp::ProblemKind::P1,
            ProblemArg::P3 => lapmcap::ocp::ProblemKind::P3,
        },
        kappa: a.kappa,
        json: a.json.clone(),
    };
    let json = lapmcap::ocp::run_solve_command(&cmd)?;
    match &a.json {
        None => emit(&format!("{json}\n")),
        Some(p) => emit(&format!("lapmcap solve: wrote {}\n", p.display())),
    }
    Ok(0)
}

fn progress_bar(hidden: bool, msg: &str) -> ProgressBar {
    let pb = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr())
    };
    pb.set_style(
        ProgressStyle::with_template("{msg:12} [{bar:30}] {percent:>3}%")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

fn load_vehicle(p: &Option<PathBuf>) -> Result<Vehicle> {
    match p {
        Some(p) => Vehicle::from_file(p),
        None => Ok(Vehicle::f1_hybrid()),
    }
}

fn load_map(r: &ReadArgs) -> Result<(ChannelMap, String)> {
    match &r.map {
        Some(p) => Ok((ChannelMap::from_file(p)?, p.display().to_string())),
        None => Ok((ChannelMap::canonical(), "canonical".to_string())),
    }
}

fn read_session(path: &Path, data: &[u8], map: &ChannelMap, hidden: bool) -> Result<Session> {
    let pb = progress_bar(hidden, "reading");
    let session = Session::from_bytes(path, data, map, &|done, total| {
        pb.set_length(total);
        pb.set_position(done);
    });
    pb.finish_and_clear();
    session
}

/// Writes to stdout; a closed pipe (e.g. `| head`) is not an error.
fn emit(s: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(s.as_bytes()).and_then(|_| out.flush());
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<String> {
    serde_json::to_string_pretty(v)
        .map_err(|e| Error::Usage(format!("serialising the report: {e}")))
}

fn ingest(a: IngestArgs) -> Result<u8> {
    let vehicle = load_vehicle(&a.read.vehicle)?;
    let (map, map_name) = load_map(&a.read)?;
    if let Some(dir) = &a.out_dir {
        if !dir.is_dir() {
            return Err(Error::input(dir, "--out-dir", "not an existing directory"));
        }
    }
    let opts = TableOptions {
        ds: a.ds,
        curvature: CurvatureOptions {
            source: a.curvature_source.into(),
            smoothing_m: a.curvature_smoothing,
            min_speed_mps: a.curvature_min_speed,
        },
        grip: GripOptions {
            throttle_threshold: a.throttle_threshold,
            min_speed_mps: a.gl_min_speed,
        },
    };
    let hidden = a.json || a.quiet;
    let mut clock = Stopwatch::new();
    // One mapping of the input serves the analysis and the faithful copy.
    let data = lapmcap::ingest::reader::map_file(&a.input)?;
    let session = read_session(&a.input, &data, &map, hidden)?;
    clock.lap("read");
    let (info, table) = session.table(a.lap, &vehicle, &opts)?;
    clock.lap("lap table");
    if let Some(out) = &a.export_table {
        table.export(out)?;
        clock.lap("export table");
    }
    let given = match &a.envelope {
        Some(p) => Some((
            lapmcap::envelope::read_envelope_json(p)?,
            p.display().to_string(),
        )),
        None => None,
    };
    let choice = choose_envelope(&table.gl_samples, given, a.kappa, a.identify_kappa)?;
    clock.lap("envelope");
    if let Some(dir) = &a.export_evidence {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let ev = fit_evidence(
            &choice.envelope,
            &table.gl_samples,
            &EvidenceOptions::default(),
        );
        let stem = a
            .input
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        ev.write_csv(dir, &stem)?;
        clock.lap("evidence");
    }
    let optimal = if a.no_solve {
        None
    } else {
        let pb = progress_bar(hidden, "solving");
        pb.set_length(2);
        let r = solve_lap(&table, &vehicle, &choice.envelope);
        pb.finish_and_clear();
        clock.lap("solve p1 + p3");
        Some(r?)
    };
    let study = Study {
        input: &a.input,
        table: &table,
        envelope: &choice,
        optimal: optimal.as_ref(),
    };
    let out = |ext: &str| output_path(&a.input, a.out_dir.as_deref(), ext);
    let (mcap_out, rrd_out, summary_out) =
        (out("lapmcap.mcap")?, out("rrd")?, out("summary.json")?);
    write_lapmcap(
        &mcap_out,
        &data,
        &study,
        info.number,
        &vehicle.name,
        a.output_encoding,
    )?;
    drop(data);
    clock.lap("write mcap");
    write_rrd(&rrd_out, &study)?;
    clock.lap("write rrd");
    write_summary(&summary_out, &summary(&study, info.number, &vehicle.name))?;
    clock.lap("write summary");
    let written = vec![mcap_out, rrd_out, summary_out];
    let report = IngestReport {
        measured: MeasuredReport::new(&session, &map_name, &vehicle, &info, &table),
        envelope: choice,
        optimal,
        outputs: written,
        timings_s: clock.stages,
    };
    if a.json {
        emit(&format!("{}\n", to_json(&report)?));
    } else {
        let mut o = render_measured(&report.measured, a.export_table.as_deref());
        render_envelope(&mut o, &report.envelope);
        if let Some(opt) = &report.optimal {
            render_optimal(&mut o, report.measured.measured_euler_time_s, opt);
        }
        if let Some(d) = &a.export_evidence {
            let _ = writeln!(o, "evidence {}", d.display());
        }
        for p in &report.outputs {
            let _ = writeln!(o, "wrote    {}", p.display());
        }
        let total: f64 = report.timings_s.iter().map(|(_, t)| t).sum();
        let parts: Vec<String> = report
            .timings_s
            .iter()
            .map(|(n, t)| format!("{n} {t:.3}"))
            .collect();
        let _ = writeln!(o, "timing   {total:.3} s: {}", parts.join(", "));
        emit(&o);
    }
    Ok(0)
}

#[derive(serde::Serialize)]
struct IngestReport {
    measured: MeasuredReport,
    envelope: EnvelopeChoice,
    optimal: Option<Optimal>,
    outputs: Vec<PathBuf>,
    /// Wall time of each stage [s].
    timings_s: Vec<(String, f64)>,
}

/// Wall time per stage.
struct Stopwatch {
    last: std::time::Instant,
    stages: Vec<(String, f64)>,
}

impl Stopwatch {
    fn new() -> Self {
        Stopwatch {
            last: std::time::Instant::now(),
            stages: Vec::new(),
        }
    }

    fn lap(&mut self, name: &str) {
        let now = std::time::Instant::now();
        self.stages
            .push((name.to_string(), (now - self.last).as_secs_f64()));
        self.last = now;
    }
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

fn render_envelope(o: &mut String, c: &EnvelopeChoice) {
    let e = &c.envelope;
    let _ =
        writeln!(
        o,
        "envelope {}: c1 = {:.4e} 1/m, c2 = {:.4e} 1/s, c3 = {:.4} m/s², r+ = {:.4}, r- = {:.4}{}",
        c.source,
        e.c1,
        e.c2,
        e.c3,
        e.r_pos,
        e.r_neg,
        if c.kappa != 1.0 { format!(" (κ = {:.4})", c.kappa) } else { String::new() }
    );
    if let Some(f) = &c.fit {
        let _ = writeln!(
            o,
            "fit      {} points, Σδ = {:.4} m/s² (rms δ {:.4}), {} iterations, {}",
            f.n_points,
            f.objective,
            f.rms_distance,
            f.iterations,
            if f.converged {
                "converged"
            } else {
                "NOT converged"
            }
        );
    }
    if let Some(k) = &c.kappa_fit {
        let _ = writeln!(
            o,
            "kappa    κ = {:.4}: Σδ {:.4} (base {:.4})",
            k.kappa, k.objective, k.base_objective
        );
    }
}

fn render_laps(out: &mut String, laps: &[lapmcap::lap::LapInfo]) {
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
    let _ = writeln!(o, "laps");
    render_laps(&mut o, &r.laps);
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
    let _ = writeln!(
        o,
        "gamma    source {}, smoothing σ = {} m, floor {} m/s ({} samples below), RMS {:.3e} 1/m",
        r.curvature.source,
        r.curvature.smoothing_m,
        r.curvature.min_speed_mps,
        r.curvature.excluded_samples,
        r.curvature.rms_1pm
    );
    let _ = writeln!(
        o,
        "grip     {} of {} nodes grip-limited, {} samples",
        r.grip_limited_nodes, r.nodes, r.grip_limited_samples
    );
    if let Some(t) = table {
        let _ = writeln!(o, "table    {}", t.display());
    }
    o
}

#[derive(serde::Serialize)]
struct InspectReport {
    input: PathBuf,
    channels: Vec<reader::ChannelInfo>,
    map: String,
    telemetry: Option<InspectTelemetry>,
    telemetry_error: Option<String>,
}

#[derive(serde::Serialize)]
struct InspectTelemetry {
    signals: Vec<lapmcap::ingest::Resolved>,
    time_base: String,
    read: lapmcap::ingest::ReadStats,
    laps: Vec<lapmcap::lap::LapInfo>,
}

fn inspect(a: InspectArgs) -> Result<u8> {
    let (map, map_name) = load_map(&a.read)?;
    let data = reader::map_file(&a.input)?;
    let channels = reader::scan_channels(&a.input, &data)?;
    let (telemetry, telemetry_error) = match read_session(&a.input, &data, &map, true) {
        Ok(s) => (
            Some(InspectTelemetry {
                signals: s.telemetry.resolved.clone(),
                time_base: s.telemetry.base.key().to_string(),
                read: s.telemetry.stats.clone(),
                laps: s.laps.clone(),
            }),
            None,
        ),
        Err(e @ (Error::NoTelemetry { .. } | Error::Input { .. })) => (None, Some(e.to_string())),
        Err(e) => return Err(e),
    };
    let r = InspectReport {
        input: a.input.clone(),
        channels,
        map: map_name,
        telemetry,
        telemetry_error,
    };
    if a.json {
        emit(&format!("{}\n", to_json(&r)?));
        return Ok(0);
    }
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
    let _ = writeln!(o, "map      {}", r.map);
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
            let _ = writeln!(o, "laps");
            render_laps(&mut o, &t.laps);
        }
        (None, Some(e)) => {
            let _ = writeln!(o, "telemetry none: {e}");
        }
        _ => {}
    }
    emit(&o);
    Ok(0)
}

/// A rate with a precision that suits it (beacons publish well below 1 Hz).
fn fmt_rate(r: f64) -> String {
    if r >= 10.0 {
        format!("{r:.1}")
    } else {
        format!("{r:.3}")
    }
}

fn simulate(a: SimulateArgs) -> Result<u8> {
    let vehicle = load_vehicle(&a.vehicle)?;
    let track = SimTrack::load(&a.track)?;
    let envelope = match &a.envelope {
        Some(p) => lapmcap::envelope::read_envelope_json(p)?,
        None => sim::default_envelope(),
    };
    let opts = SimOptions {
        envelope,
        power_w: a.power,
        laps: a.laps,
        out_in_laps: !a.no_out_in,
        rate_hz: a.rate,
        noise: !a.no_noise,
        seed: a.seed,
        grip_spread: a.grip_spread,
    };
    let session = sim::simulate(&track, &vehicle, &opts)?;
    // A fixed start time keeps the output byte-for-byte reproducible.
    let t0_ns = 1_700_000_000_000_000_000;
    sim::write::write_mcap(&a.output, &session, a.layout, t0_ns)?;
    if let Some(p) = &a.truth {
        lapmcap::output::write_bytes_atomic(p, to_json(&session.truth)?.as_bytes())?;
    }
    if a.json {
        emit(&format!("{}\n", to_json(&session.truth)?));
    } else {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "wrote {} ({} samples, {} layout): {} on {} ({:.1} m)",
            a.output.display(),
            session.samples.len(),
            a.layout.name(),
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
        emit(&o);
    }
    Ok(0)
}
