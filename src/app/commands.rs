//! The subcommands: each turns its flags into library options, makes one library call and
//! hands the result to `render` (text, or JSON with `--json`). Progress goes to stderr
//! through indicatif and is hidden in JSON/quiet mode and when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use lapmcap::atomic::write_bytes_atomic;
use lapmcap::envelope::{
    fit_gl_file, read_envelope_json, EnvelopeRequest, FitBounds, FitOptions, Loss, ShapeKind,
    SpeedKind,
};
use lapmcap::ingest::ChannelMap;
use lapmcap::lap::{CurvatureOptions, GripOptions, TableOptions};
use lapmcap::logger::ConvertOptions;
use lapmcap::outputs::OutputOptions;
use lapmcap::sim::{self, SimOptions, SimTrack};
use lapmcap::study::{self, Progress, SolveRequest, StudyOptions};
use lapmcap::vehicle::identify::IdentifyOptions;
use lapmcap::vehicle::Vehicle;
use lapmcap::{Error, Result};

use crate::cli::{
    BatchArgs, Cli, Command, CompareArgs, ConvertArgs, EnvelopeArgs, FitArgs, FitSettings, GridArg,
    IdentifyArgs, IngestArgs, InspectArgs, LapArgs, MapArg, ReportArgs, SimulateArgs, SolveArgs,
    StudyArgs, SweepArgs, VehicleArg,
};
use crate::cli::{LapSourceArgs, OnOff, PlanArgs};
use crate::render;

/// Runs one command; returns the exit code on success.
pub fn run(cli: Cli) -> Result<u8> {
    match cli.command {
        Command::Ingest(a) => ingest(a),
        Command::Inspect(a) => inspect(a),
        Command::Fit(a) => fit(a),
        Command::Solve(a) => solve(a),
        Command::Simulate(a) => simulate(a),
        Command::Convert(a) => convert(a),
        Command::Compare(a) => compare(*a),
        Command::Report(a) => report(a),
        Command::Identify(a) => identify(a),
        Command::Sweep(a) => sweep(*a),
        Command::Plan(a) => plan(*a),
        Command::Batch(a) => batch(*a),
    }
}

/// The study options of the shared flag group, for lap `lap`; also sets the record-size
/// limit of every MCAP read.
fn study_options(a: &StudyArgs, lap: Option<i64>, solve: bool) -> Result<StudyOptions> {
    lapmcap::ingest::records::set_max_record_size(a.limit.max_record_size);
    Ok(StudyOptions {
        map: map(&a.map)?,
        vehicle: vehicle(&a.vehicle)?,
        lap,
        table: table_options(&a.grid, &a.lap_args),
        envelope: envelope_request(&a.envelope)?,
        solve,
        accept_warnings: a.accept_warnings,
        track_length_m: a.track_length,
        ..StudyOptions::default()
    })
}

fn batch(a: BatchArgs) -> Result<u8> {
    let shard =
        lapmcap::batch::Shard::resolve(a.shard.as_deref(), a.shards, &|k| std::env::var(k).ok())?;
    let study = StudyOptions {
        identify: a.identify_vehicle.then(|| IdentifyOptions {
            mass_kg: a.mass,
            ..IdentifyOptions::default()
        }),
        ..study_options(&a.study, None, true)?
    };
    let opts = lapmcap::batch::BatchOptions {
        study,
        out_dir: a.out.clone(),
        shard,
        force: a.force,
        outputs: a.outputs,
        encoding: a.output_encoding,
        cancel: None,
    };
    let bar = SessionBar(progress_bar(
        a.json || a.quiet,
        "sessions [{bar:30}] {pos}/{len} {elapsed_precise} (eta {eta})",
    ));
    let done = lapmcap::batch::run(&a.manifest, &opts, &bar)?;
    if a.json {
        render::emit(&render::to_json(&done)?);
    } else {
        render::emit(&render::batch_text(&done));
    }
    Ok(if done.any_failed() { 1 } else { 0 })
}

/// The session count of a batch.
struct SessionBar(ProgressBar);

impl Progress for SessionBar {
    fn update(&self, _stage: &str, done: u64, total: u64) {
        self.0.set_length(total);
        self.0.set_position(done);
    }

    fn finish(&self, _stage: &str) {
        self.0.finish_and_clear();
    }
}

fn report(a: ReportArgs) -> Result<u8> {
    let input = match (&a.input, &a.sweep, &a.plan) {
        (Some(input), _, _) => input,
        (None, sweep, Some(plan)) => {
            let done = lapmcap::report::plan::write_plan_report(plan, sweep.as_deref(), &a.out)?;
            if a.json {
                render::emit(&render::to_json(&done)?);
            } else {
                render::emit(&render::plan_report_text(&done));
            }
            return Ok(0);
        }
        (None, Some(sweep), None) => {
            let done = lapmcap::report::sweep::write_sweep_report(sweep, &a.out)?;
            if a.json {
                render::emit(&render::to_json(&done)?);
            } else {
                render::emit(&render::sweep_report_text(&done));
            }
            return Ok(0);
        }
        (None, None, None) => {
            return Err(Error::Usage(
                "report needs a LAP, --sweep SWEEP.json or --plan PLAN.json".into(),
            ))
        }
    };
    let opts = study_options(&a.study, a.lap, true)?;
    let bar = Bar::new(a.json || a.quiet);
    let done = match (&a.sweep, &a.plan) {
        (Some(sweep), None) => {
            lapmcap::report::report_with_sweep(input, &opts, sweep, &a.out, &bar)?
        }
        (None, None) => lapmcap::report::report(input, &opts, &a.out, &bar)?,
        (sweep, plan) => lapmcap::report::report_with_documents(
            input,
            &opts,
            sweep.as_deref(),
            plan.as_deref(),
            &a.out,
            &bar,
        )?,
    };
    if a.json {
        render::emit(&render::to_json(&done)?);
    } else {
        render::emit(&crate::compare_view::report_text(&done));
    }
    Ok(0)
}

fn identify(a: IdentifyArgs) -> Result<u8> {
    let study = StudyOptions {
        table: table_options(
            &GridArg {
                ds: TableOptions::default().ds,
            },
            &a.lap_args,
        ),
        accept_warnings: a.accept_warnings,
        ..StudyOptions::default()
    };
    let opts = IdentifyOptions {
        mass_kg: a.mass,
        ..IdentifyOptions::default()
    };
    let r = study::identify_file(&a.input, map(&a.map)?.as_ref(), &study, &opts)?;
    let toml = r.identified.to_toml(&a.input);
    if let Some(p) = &a.output {
        write_bytes_atomic(p, toml.as_bytes())?;
    }
    if a.json {
        render::emit(&render::to_json(&r)?);
    } else {
        render::emit(&render::identify_text(&r, a.output.as_deref(), &toml));
    }
    Ok(0)
}

fn compare(a: CompareArgs) -> Result<u8> {
    let study = study_options(&a.study, a.lap, true)?;
    let req = crate::compare_view::request(&a, study)?;
    let bar = crate::compare_view::LapBar::new(a.json || a.quiet);
    let report = lapmcap::compare::run(&req, &bar)?;
    bar.finish();
    if a.json {
        render::emit(&render::to_json(&report)?);
    } else {
        render::emit(&crate::compare_view::text(&report));
    }
    Ok(if report.passed { 0 } else { 1 })
}

fn convert(a: ConvertArgs) -> Result<u8> {
    let opts = ConvertOptions {
        encoding: a.encoding,
        finish_line: a.finish_line,
        ..ConvertOptions::default()
    };
    let report = lapmcap::logger::convert_file(&a.input, &a.output, &opts)?;
    if a.json {
        render::emit(&render::to_json(&report)?);
    } else {
        render::emit(&render::convert_text(&a.input, &a.output, &report));
    }
    Ok(0)
}

fn vehicle(a: &VehicleArg) -> Result<Vehicle> {
    match &a.vehicle {
        Some(p) => Vehicle::from_file(p),
        None => Ok(Vehicle::f1_hybrid()),
    }
}

fn map(a: &MapArg) -> Result<Option<(ChannelMap, String)>> {
    match &a.map {
        Some(p) => Ok(Some((ChannelMap::from_file(p)?, p.display().to_string()))),
        None => Ok(None),
    }
}

fn table_options(grid: &GridArg, lap: &LapArgs) -> TableOptions {
    TableOptions {
        ds: grid.ds,
        curvature: CurvatureOptions {
            source: lap.curvature_source,
            smoothing_m: lap.curvature_smoothing,
            min_speed_mps: lap.curvature_min_speed,
            close_heading: lap.close_heading,
        },
        grip: GripOptions {
            rule: lap.gl_rule,
            throttle_threshold: lap.throttle_threshold,
            full_throttle: lap.full_throttle,
            min_speed_mps: lap.gl_min_speed,
            boundary_margin: lap.gl_boundary_margin,
            ..GripOptions::default()
        },
        accel_long: lap.accel_long_source,
    }
}

fn fit_options(a: &FitSettings) -> FitOptions {
    FitOptions {
        // clap holds --fit-loss to Loss::NAMES.
        loss: Loss::named(&a.fit_loss, a.fit_inside_weight).unwrap_or(Loss::Distance),
        bounds: match a.fit_bounds.as_str() {
            "none" => FitBounds::none(),
            kind => FitBounds {
                percentile_margin: Some(a.fit_margin),
                combined: kind == "combined",
                ..FitBounds::default()
            },
        },
        // clap holds --fit-speed-model to held-out and SpeedKind's names.
        speed_model: SpeedKind::named(&a.fit_speed_model),
        // clap holds --fit-shape to ShapeKind's names.
        shape: ShapeKind::named(&a.fit_shape).unwrap_or_default(),
        ..FitOptions::default()
    }
}

fn envelope_request(a: &EnvelopeArgs) -> Result<EnvelopeRequest> {
    let given = match &a.envelope {
        Some(p) => Some((read_envelope_json(p)?, p.display().to_string())),
        None => None,
    };
    Ok(EnvelopeRequest {
        fit: fit_options(&a.fit),
        given,
        kappa: a.kappa,
        identify_kappa: a.identify_kappa,
    })
}

/// A progress bar on stderr, one stage at a time.
struct Bar(ProgressBar);

/// A progress bar on stderr drawn with `template`, hidden when asked (and by indicatif
/// when stderr is not a terminal).
pub fn progress_bar(hidden: bool, template: &str) -> ProgressBar {
    let pb = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr())
    };
    pb.set_style(
        ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb
}

impl Bar {
    fn new(hidden: bool) -> Bar {
        Bar(progress_bar(hidden, "{msg:12} [{bar:30}] {percent:>3}%"))
    }
}

impl Progress for Bar {
    fn update(&self, stage: &str, done: u64, total: u64) {
        if self.0.message() != stage {
            self.0.reset();
            self.0.set_message(stage.to_string());
        }
        self.0.set_length(total);
        self.0.set_position(done);
    }

    fn finish(&self, _stage: &str) {
        self.0.finish_and_clear();
    }
}

fn ingest(a: IngestArgs) -> Result<u8> {
    let opts = study_options(&a.study, a.lap, !a.no_solve)?;
    let opts = StudyOptions {
        identify: a.identify_vehicle.then(|| IdentifyOptions {
            mass_kg: a.mass,
            ..IdentifyOptions::default()
        }),
        ..opts
    };
    if let Some(dir) = &a.out_dir {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let out = OutputOptions {
        out_dir: a.out_dir.clone(),
        encoding: a.output_encoding,
        export_table: a.export_table.clone(),
        export_evidence: a.export_evidence.clone(),
    };
    let bar = Bar::new(a.json || a.quiet);
    let done = lapmcap::outputs::ingest(&a.input, &opts, &out, &bar)?;
    // Repairs and accepted findings on stderr too (stdout may be JSON).
    for w in &done.study.warnings {
        eprintln!("lapmcap: warning: {w}");
    }
    if a.json {
        render::emit(&render::to_json(&render::IngestReport::of(&done))?);
    } else {
        render::emit(&render::ingest_text(&done));
    }
    Ok(0)
}

fn inspect(a: InspectArgs) -> Result<u8> {
    lapmcap::ingest::records::set_max_record_size(a.limit.max_record_size);
    let r = study::inspect(&a.input, map(&a.map)?.as_ref())?;
    if a.json {
        render::emit(&render::to_json(&r)?);
    } else {
        render::emit(&render::inspect_text(&r));
    }
    Ok(0)
}

fn fit(a: FitArgs) -> Result<u8> {
    let (report, check) = fit_gl_file(&a.csv, &fit_options(&a.fit))?;
    if a.json {
        render::emit(&(lapmcap::envelope::envelope_json(&report.envelope) + "\n"));
    } else {
        render::emit(&render::fit_text(&a.csv, &report, &check));
    }
    Ok(0)
}

fn solve(a: SolveArgs) -> Result<u8> {
    let req = SolveRequest {
        curvature: a.curvature.clone(),
        ds: a.grid.ds,
        vehicle: vehicle(&a.vehicle)?,
        envelope: a.envelope.clone(),
        problem: a.problem,
        kappa: a.kappa,
    };
    let sol = study::solve_profile(&req)?;
    let text = render::to_json(&sol)?;
    match &a.json {
        None => render::emit(&text),
        Some(p) => {
            write_bytes_atomic(p, text.as_bytes())?;
            render::emit(&format!("lapmcap solve: wrote {}\n", p.display()));
        }
    }
    Ok(0)
}

/// The lap of `sweep` and `plan` (`cmd` names the command in the usage error): a LAP
/// studied up to its envelope (fitted, or `--envelope`), or `--curvature` with
/// `--envelope`.
fn lap_input(
    cmd: &str,
    a: &LapSourceArgs,
    grid: &GridArg,
    veh: &Vehicle,
) -> Result<lapmcap::study::SweepInput> {
    use lapmcap::study::SweepInput;
    Ok(match (&a.input, &a.curvature, &a.envelope) {
        (None, Some(c), Some(e)) => SweepInput::Profile {
            curvature: c.clone(),
            envelope: e.clone(),
        },
        (Some(lap), _, given) => SweepInput::Lap {
            input: lap.clone(),
            study: Box::new(StudyOptions {
                map: map(&a.map)?,
                vehicle: veh.clone(),
                lap: a.lap,
                table: table_options(grid, &a.lap_args),
                envelope: EnvelopeRequest {
                    fit: fit_options(&a.fit),
                    given: match given {
                        Some(p) => Some((read_envelope_json(p)?, p.display().to_string())),
                        None => None,
                    },
                    kappa: None,
                    identify_kappa: false,
                },
                solve: false,
                accept_warnings: a.accept_warnings,
                ..StudyOptions::default()
            }),
        },
        _ => {
            return Err(Error::Usage(format!(
                "{cmd} needs a LAP, or --curvature C.csv with --envelope E.json"
            )))
        }
    })
}

/// `sweep`: exit 0 when every point solved, 3 when one failed (the outputs, which
/// report each point's error, are written either way).
fn sweep(a: SweepArgs) -> Result<u8> {
    use lapmcap::ocp::SweepOptions;
    use lapmcap::study::SweepRequest;
    lapmcap::ingest::records::set_max_record_size(a.limit.max_record_size);
    let veh = vehicle(&a.vehicle)?;
    let input = lap_input("sweep", &a.source, &a.grid, &veh)?;
    let json_stdout = a.json.as_deref().is_some_and(|p| p.as_os_str() == "-");
    let req = SweepRequest {
        input,
        ds: a.grid.ds,
        vehicle: veh,
        fuel_mj: a.fuel_mj,
        battery_delta_mj: a.battery_delta_mj,
        kappa: a.kappa,
        mass_kg: a.mass_kg,
        options: SweepOptions {
            persistent: !a.no_persistent,
            workers: a.workers.unwrap_or(0),
            ..SweepOptions::default()
        },
    };
    // Every output path checked before the solves, so a typo fails in a second.
    let files: Vec<std::path::PathBuf> = [&a.csv, &a.parquet]
        .into_iter()
        .flatten()
        .cloned()
        .chain(a.json.clone().filter(|_| !json_stdout))
        .collect();
    lapmcap::atomic::check_writable(&files)?;
    let bar = Bar::new(json_stdout || a.quiet);
    let report = study::run_sweep(&req, &bar)?;
    let text = render::to_json(&report)?;
    let mut staged = Vec::new();
    let mut rrd_written = None;
    if let Some(p) = &a.csv {
        staged.push(report.stage_table(p, false)?);
    }
    if let Some(p) = &a.parquet {
        staged.push(report.stage_table(p, true)?);
    }
    if let Some(p) = a.json.as_ref().filter(|_| !json_stdout) {
        staged.push(
            lapmcap::atomic::stage(p, |f| {
                use std::io::Write;
                f.write_all(text.as_bytes()).map_err(|e| Error::io(p, e))
            })?
            .0,
        );
    }
    let figures = match &a.out {
        Some(dir) => {
            let figures = lapmcap::report::sweep::write_sweep_figures(&report, dir)?;
            let rrd = dir.join("sweep.rrd");
            staged.push(lapmcap::outputs::rrd::sweep::stage_sweep_rrd(
                &rrd, &report,
            )?);
            rrd_written = Some(rrd);
            figures
        }
        None => Vec::new(),
    };
    lapmcap::atomic::commit_all(staged)?;
    if json_stdout {
        render::emit(&text);
    } else {
        let written: Vec<&std::path::Path> = files
            .iter()
            .map(|p| p.as_path())
            .chain(
                figures
                    .iter()
                    .flat_map(|f| [f.png.as_path(), f.svg.as_path()]),
            )
            .chain(rrd_written.as_deref())
            .collect();
        render::emit(&render::sweep_text(&report, &written));
    }
    Ok(if report.failed() > 0 { 3 } else { 0 })
}

/// `plan`: exit 0 with a plan; 3 when the race cannot be run on its fuel (the message
/// says the least fuel it needs) or a solve fails; 2 for bad input.
fn plan(a: PlanArgs) -> Result<u8> {
    use lapmcap::ocp::plan::PlanOptions;
    use lapmcap::study::PlanRequest;
    lapmcap::ingest::records::set_max_record_size(a.limit.max_record_size);
    let veh = vehicle(&a.vehicle)?;
    let input = lap_input("plan", &a.source, &a.grid, &veh)?;
    let json_stdout = a.json.as_deref().is_some_and(|p| p.as_os_str() == "-");
    let req = PlanRequest {
        input,
        ds: a.grid.ds,
        vehicle: veh,
        race_laps: a.race_laps as usize,
        fuel_total_mj: a.fuel_total_mj,
        battery_start_mj: a.battery_start_mj,
        battery_end_min_mj: a.battery_end_min_mj,
        fuel_mass: a.fuel_mass == OnOff::On,
        kappa_per_lap: a.kappa_per_lap,
        grip_per_kg: a.grip_per_kg,
        check_monolithic: a.check_monolithic,
        options: PlanOptions {
            workers: a.workers.unwrap_or(0),
            max_iter: a.max_iter as usize,
            ..PlanOptions::default()
        },
    };
    let files: Vec<std::path::PathBuf> = a
        .json
        .clone()
        .filter(|_| !json_stdout)
        .into_iter()
        .collect();
    lapmcap::atomic::check_writable(&files)?;
    let bar = Bar::new(json_stdout || a.quiet);
    let report = study::run_plan(&req, &bar)?;
    let text = render::to_json(&report)?;
    let mut staged = Vec::new();
    if let Some(p) = a.json.as_ref().filter(|_| !json_stdout) {
        staged.push(
            lapmcap::atomic::stage(p, |f| {
                use std::io::Write;
                f.write_all(text.as_bytes()).map_err(|e| Error::io(p, e))
            })?
            .0,
        );
    }
    let mut rrd_written = None;
    let figures = match &a.out {
        Some(dir) => {
            let figures = lapmcap::report::plan::write_plan_figures(&report, dir)?;
            let rrd = dir.join("plan.rrd");
            let doc = lapmcap::study::PlanDocument::of(&report)?;
            staged.push(lapmcap::outputs::rrd::plan::stage_plan_rrd(&rrd, &doc)?);
            rrd_written = Some(rrd);
            figures
        }
        None => Vec::new(),
    };
    lapmcap::atomic::commit_all(staged)?;
    if json_stdout {
        render::emit(&text);
    } else {
        let written: Vec<&std::path::Path> = files
            .iter()
            .map(|p| p.as_path())
            .chain(
                figures
                    .iter()
                    .flat_map(|f| [f.png.as_path(), f.svg.as_path()]),
            )
            .chain(rrd_written.as_deref())
            .collect();
        render::emit(&render::plan_text(&report, &written));
    }
    Ok(0)
}

fn simulate(a: SimulateArgs) -> Result<u8> {
    let vehicle = vehicle(&a.vehicle)?;
    let track = SimTrack::load(&a.track)?;
    let envelope = match &a.envelope {
        Some(p) => read_envelope_json(p)?,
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
        brake_early: a.brake_early.clone(),
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &vehicle, &opts)?;
    sim::write::write_session(&a.output, a.truth.as_deref(), &session, a.layout)?;
    if a.json {
        render::emit(&render::to_json(&session.truth)?);
    } else {
        render::emit(&render::simulate_text(
            &a.output, &session, a.layout, &vehicle, &track,
        ));
    }
    Ok(0)
}
