//! The fidelity benchmark (issue 21): how close lapmcap's estimates come to the truth, not
//! how fast. It prints, per case, the errors against what is known to be true:
//!
//! - **simulated laps** (`lapmcap::sim`, the truth known): the repository's GP circuit and,
//!   with `../shared`, the real Spa, Budapest and Silverstone racing lines; the F1 car (the simulator's
//!   default envelope) and the GT car (`envelope::synth::REFERENCE_ENVELOPE`); a driver at
//!   the limit and one who is not (a fifth of the lap at 75 % of the grip, lift-and-coast
//!   80 m before braking zones, a throttle sensor saturating at 0.985); sensor noise; all
//!   sensors, GPS only (speed, x/y, throttle, lap: the accelerations derived), and on two
//!   circuits GPS only without throttle or brake (a lap timer's file: the throttle
//!   derived from the power the car puts down) and GPS only at a logger's rates (`gps10`:
//!   the `split` layout at 50 Hz, the GPS at 10 Hz, the speed at 25 Hz). Columns:
//!   γ RMS error / the track's RMS curvature, the worst |a_lat,max / truth − 1| over the
//!   fit's speed range, r± errors, the identified P/m and c_d0/m errors, P1 against the
//!   measured lap and against P1 of the true car with the true envelope on the same
//!   curvature;
//! - **real laps**: MoTeC's `Sample1.ld` laps 1–4 and the fastest lap of every file of
//!   `../shared/data/real`, each with the car identified from its log: P1 and P3 against the
//!   measured lap, and the 95th percentile of the grip-limited nodes' normalised radius
//!   √((a_lat/A)² + (a_p/(r·A))²) per speed band (10 m/s bands with ≥ 50 nodes for MoTeC,
//!   5 m/s bands with ≥ 40 nodes for the shared logs, as their acceptance reads).
//!
//! Run: `cargo bench --bench fidelity` (every case), `-- --quick` (the GP circuit only),
//! `-- --only TEXT` (the simulated cases whose name contains TEXT), `-- --curvature SOURCE`
//! (the simulated cases' curvature source instead of `auto`), `-- --smoothing M` (their
//! curvature σ instead of the cross-validated one), `-- --verbose` (the
//! derivations and the identification of each case on stderr), `-- --json PATH` (the
//! rows as JSON too, for a before/after comparison), `-- --fit-loss distance|asymmetric|trimmed|screened`
//! (every case's fit loss instead of the default), `-- --fit-shape auto|half-ellipses|combined`
//! (every case's envelope shape instead of the default, auto), `-- --inside-weight W` (the inside
//! weight of the asymmetric or screened loss instead of the default; alone, the screened
//! loss's), `-- --fit-bounds combined` (the fit's bounds with the combined floor on the
//! normalised radius too), `-- --no-course` (the simulated sessions read without their GPS course, as
//! before it was logged), `-- --no-noise` (the simulated sessions without sensor noise:
//! what is left is the estimators' own bias), `-- --dump DIR` (each simulated case's γ
//! and the track's on the lap's grid, with the speed, as `DIR/<case>.csv`), `-- --keep`
//! (the simulated sessions' MCAP files are left in the temporary folder it names).

use std::path::{Path, PathBuf};

use lapmcap::envelope::{check_envelope, CheckOptions, Envelope};
use lapmcap::ingest::{ChannelMap, Signal};
use lapmcap::lap::curvature::Polyline;
use lapmcap::lap::LapTable;
use lapmcap::ocp::{self, Problem, SolveOptions};
use lapmcap::sim::{self, DriverOptions, SimOptions, SimTrack};
use lapmcap::study::{Input, NoProgress, Study, StudyOptions};
use lapmcap::vehicle::identify::IdentifyOptions;
use lapmcap::vehicle::Vehicle;
use serde::Serialize;

#[path = "../support/motec_sample.rs"]
mod sample;

const T0: u64 = 1_700_000_000_000_000_000;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shared() -> Option<PathBuf> {
    let dir = std::env::var_os("LAPMCAP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("..").join("shared"));
    dir.join("DESIGN.md").is_file().then_some(dir)
}

/// The driver who is not always at the limit.
fn real_driver() -> DriverOptions {
    DriverOptions {
        inside_fraction: 0.2,
        inside_grip: 0.75,
        lift_and_coast_m: 80.0,
        throttle_saturation: 0.985,
        throttle_noise: 0.002,
    }
}

/// One simulated case's errors against the truth (fractions; NaN where not available).
#[derive(Debug, Clone, Serialize)]
struct SimRow {
    case: String,
    curvature: String,
    accel_long: String,
    gamma_rms_err: f64,
    a_lat_max_err: f64,
    r_pos_err: f64,
    r_neg_err: f64,
    p_per_m_err: f64,
    cd0_per_m_err: f64,
    p1_vs_measured: f64,
    p1_vs_truth_p1: f64,
    /// The fitted envelope's combined radius (1: the half-ellipses).
    rho: f64,
    error: Option<String>,
}

/// One real lap.
#[derive(Debug, Clone, Serialize)]
struct RealRow {
    case: String,
    measured_s: f64,
    p1_vs_measured: f64,
    p3_vs_measured: f64,
    /// The fitted envelope's combined radius (1: the half-ellipses).
    rho: f64,
    /// (band low [m/s], nodes, q95 radius).
    bands: Vec<(f64, usize, f64)>,
    bands_outside: usize,
    error: Option<String>,
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// The q95 normalised radius of the grip-limited nodes per band of `width` m/s with at
/// least `min` nodes.
fn radius_bands(t: &LapTable, e: &Envelope, width: f64, min: usize) -> Vec<(f64, usize, f64)> {
    let opts = CheckOptions {
        band_mps: width,
        min_points: min,
        ..CheckOptions::default()
    };
    check_envelope(e, &t.grip_limited_nodes(), &opts)
        .bands
        .iter()
        .map(|b| (b.stats.v_lo_mps, b.stats.points, b.radius_q95))
        .collect()
}

struct SimCase {
    name: String,
    track: SimTrack,
    car: Vehicle,
    envelope: Envelope,
    driver: DriverOptions,
    gps_only: bool,
    /// GPS only and no throttle either (a lap timer's file: the throttle is derived).
    no_throttle: bool,
    /// A logger's rates instead of 100 Hz everywhere: the `split` layout at 50 Hz (GPS at
    /// 10 Hz, the speed at 25 Hz), read through `fixtures/maps/split.toml`.
    logger_rates: bool,
}

fn run_sim(case: &SimCase, dir: &Path) -> SimRow {
    let mut row = SimRow {
        case: case.name.clone(),
        curvature: String::new(),
        accel_long: String::new(),
        gamma_rms_err: f64::NAN,
        a_lat_max_err: f64::NAN,
        r_pos_err: f64::NAN,
        r_neg_err: f64::NAN,
        p_per_m_err: f64::NAN,
        cd0_per_m_err: f64::NAN,
        p1_vs_measured: f64::NAN,
        p1_vs_truth_p1: f64::NAN,
        rho: f64::NAN,
        error: None,
    };
    let opts = SimOptions {
        envelope: case.envelope,
        laps: 3,
        seed: 21,
        driver: case.driver,
        rate_hz: if case.logger_rates { 50.0 } else { 100.0 },
        noise: !std::env::args().any(|a| a == "--no-noise"),
        ..SimOptions::default()
    };
    let session = match sim::simulate(&case.track, &case.car, &opts) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(format!("simulate: {e}"));
            return row;
        }
    };
    let path = dir.join(format!("{}.mcap", case.name.replace(['/', ' '], "_")));
    let layout = if case.logger_rates {
        sim::write::Layout::Split
    } else {
        sim::write::Layout::Canonical
    };
    if let Err(e) = sim::write::write_mcap(&path, &session, layout, T0) {
        row.error = Some(format!("write: {e}"));
        return row;
    }
    let base = if case.logger_rates {
        match ChannelMap::from_file(&repo().join("fixtures/maps/split.toml")) {
            Ok(m) => m,
            Err(e) => {
                row.error = Some(format!("map: {e}"));
                return row;
            }
        }
    } else {
        ChannelMap::canonical()
    };
    let no_course = std::env::args().any(|a| a == "--no-course");
    let map = (case.gps_only || no_course).then(|| {
        let mut m = base.clone();
        if no_course {
            m.signals.remove(&Signal::Course);
        }
        if !case.gps_only {
            return (m, "no course".to_string());
        }
        for s in [Signal::AccelLong, Signal::AccelLat, Signal::YawRate] {
            m.signals.remove(&s);
        }
        if case.no_throttle {
            m.signals.remove(&Signal::Throttle);
            m.signals.remove(&Signal::Brake);
        }
        (m, "gps-only".to_string())
    });
    let mut sopts = StudyOptions {
        map,
        vehicle: case.car.clone(),
        identify: Some(IdentifyOptions::default()),
        ..StudyOptions::default()
    };
    if let Some(src) = curvature_arg() {
        sopts.table.curvature.source = src;
    }
    if let Some(h) = arg_value("--smoothing") {
        sopts.table.curvature.smoothing_m = Some(h.parse().expect("--smoothing: metres"));
    }
    if let Some(l) = fit_loss_arg() {
        sopts.envelope.fit.loss = l;
    }
    if combined_floor() {
        sopts.envelope.fit.bounds.combined = true;
    }
    if let Some(shape) = fit_shape_arg() {
        sopts.envelope.fit.shape = shape;
    }
    let study = match Input::open(&path).and_then(|i| Study::run(&i, &sopts, &NoProgress)) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e.to_string());
            return row;
        }
    };
    if std::env::args().any(|a| a == "--verbose") {
        for d in &study.session.telemetry.derived {
            eprintln!("  {}: {}", case.name, d.how);
        }
        if let Some(id) = study.identified.as_ref() {
            eprintln!(
                "  {}: identified P/m {:.1} W/kg, c_d0/m {:.3e} 1/m ({}); full throttle {} of {} rows; {}",
                case.name,
                id.power_per_mass_wpkg,
                id.drag_per_mass_1pm,
                id.drag_source,
                id.full_throttle.used,
                id.full_throttle.samples,
                id.notes.join("; ")
            );
        }
    }
    let t = &study.table;
    row.curvature = t.curvature.source.to_string();
    row.accel_long = t.accel_long.source.to_string();
    let track = &case.track;
    row.gamma_rms_err = rms(t
        .s_m
        .iter()
        .zip(&t.gamma_1pm)
        .map(|(s, g)| g - track.gamma_at(*s)))
        / track.rms_curvature();
    if let Some(dir) = arg_value("--dump") {
        // s, the lap's γ, the track's and the speed on the lap's grid, one file per case.
        let mut out = String::from("s_m,gamma_1pm,truth_gamma_1pm,v_mps\n");
        for i in 0..t.s_m.len() {
            out += &format!(
                "{},{},{},{}\n",
                t.s_m[i],
                t.gamma_1pm[i],
                track.gamma_at(t.s_m[i]),
                t.v_mps[i]
            );
        }
        let file = Path::new(&dir).join(case.name.replace('/', "_") + ".csv");
        if let Err(e) = std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(&file, out)) {
            eprintln!("--dump: {}: {e}", file.display());
        }
    }
    if std::env::args().any(|a| a == "--verbose") {
        eprintln!("  {}: {}", case.name, t.curvature.smoothing);
        let len = t.s_m.len() as f64 * t.ds;
        let k = track.length_m / len;
        let scaled = rms(t
            .s_m
            .iter()
            .zip(&t.gamma_1pm)
            .map(|(s, g)| g - track.gamma_at(*s * k)))
            / track.rms_curvature();
        eprintln!(
            "  {}: lap length {:.1} m vs the track's {:.1} m ({:+.3} %); γ error with s scaled to the track {:.2} %",
            case.name,
            len,
            track.length_m,
            (len / track.length_m - 1.0) * 100.0,
            scaled * 100.0
        );
    }
    let kappa = session
        .truth
        .laps
        .iter()
        .find(|l| l.number == study.lap.number)
        .map_or(1.0, |l| l.kappa);
    let truth = case.envelope.scaled(kappa);
    let e = study.envelope.envelope;
    if let (Some(f), true) = (
        study.envelope.fit.as_ref(),
        std::env::args().any(|a| a == "--verbose"),
    ) {
        let at = |env: &Envelope, v: f64| env.a_lat_max(v);
        let vs = [f.v_min, 0.5 * (f.v_min + f.v_max), f.v_max];
        eprintln!(
            "  {}: a_lat,max at {:.1}/{:.1}/{:.1} m/s fitted {:.2}/{:.2}/{:.2}, truth {:.2}/{:.2}/{:.2}; r+ {:.3} ({:.3}), r- {:.3} ({:.3}); {} points, model {}, active bounds {:?}",
            case.name, vs[0], vs[1], vs[2],
            at(&e, vs[0]), at(&e, vs[1]), at(&e, vs[2]),
            at(&truth, vs[0]), at(&truth, vs[1]), at(&truth, vs[2]),
            e.r_pos, truth.r_pos, e.r_neg, truth.r_neg, f.n_points, f.speed_model, f.active_bounds
        );
        if let Some(c) = &f.speed_choice {
            eprintln!("  {}: speed model held out: {}", case.name, c.scores_text());
        }
    }
    if let Some(f) = study.envelope.fit.as_ref() {
        row.a_lat_max_err = (0..=100)
            .map(|k| f.v_min + (f.v_max - f.v_min) * k as f64 / 100.0)
            .map(|v| (e.a_lat_max(v) / truth.a_lat_max(v) - 1.0).abs())
            .fold(0.0, f64::max);
    }
    row.rho = e.rho;
    row.r_pos_err = e.r_pos / truth.r_pos - 1.0;
    row.r_neg_err = e.r_neg / truth.r_neg - 1.0;
    if let Some(id) = study.identified.as_ref() {
        let c = &case.car.chassis;
        row.p_per_m_err = id.power_per_mass_wpkg / (session.truth.power_w / c.mass_kg) - 1.0;
        row.cd0_per_m_err = id.drag_per_mass_1pm / (c.drag_c0_ns2pm2 / c.mass_kg) - 1.0;
    }
    if let Some(o) = study.optimal.as_ref() {
        row.p1_vs_measured = o.p1.lap_time_s / t.euler_time_s - 1.0;
        match ocp::solve(
            &t.profile(),
            &case.car,
            Problem::P1(truth),
            &SolveOptions::default(),
        ) {
            Ok(p) => row.p1_vs_truth_p1 = o.p1.lap_time_s / p.lap_time_s - 1.0,
            Err(e) => row.error = Some(format!("P1 of the truth: {e}")),
        }
    }
    row
}

fn run_real(
    name: &str,
    path: &Path,
    lap: Option<i64>,
    width: f64,
    min: usize,
    tol: f64,
) -> RealRow {
    let mut row = RealRow {
        case: name.to_string(),
        measured_s: f64::NAN,
        p1_vs_measured: f64::NAN,
        p3_vs_measured: f64::NAN,
        rho: f64::NAN,
        bands: Vec::new(),
        bands_outside: 0,
        error: None,
    };
    let mut opts = StudyOptions {
        identify: Some(IdentifyOptions::default()),
        lap,
        ..StudyOptions::default()
    };
    if let Some(l) = fit_loss_arg() {
        opts.envelope.fit.loss = l;
    }
    if combined_floor() {
        opts.envelope.fit.bounds.combined = true;
    }
    if let Some(shape) = fit_shape_arg() {
        opts.envelope.fit.shape = shape;
    }
    let study = match Input::open(path).and_then(|i| Study::run(&i, &opts, &NoProgress)) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e.to_string());
            return row;
        }
    };
    let t = &study.table;
    row.measured_s = t.euler_time_s;
    if let Some(o) = study.optimal.as_ref() {
        row.p1_vs_measured = o.p1.lap_time_s / t.euler_time_s - 1.0;
        row.p3_vs_measured = o.p3.lap_time_s / t.euler_time_s - 1.0;
    }
    row.rho = study.envelope.envelope.rho;
    row.bands = radius_bands(t, &study.envelope.envelope, width, min);
    row.bands_outside = row.bands.iter().filter(|b| (b.2 - 1.0).abs() > tol).count();
    row
}

/// `--curvature SOURCE`: the simulated cases' curvature source instead of `auto`.
fn curvature_arg() -> Option<lapmcap::lap::curvature::CurvatureSource> {
    arg_value("--curvature").map(|s| {
        s.parse()
            .expect("--curvature: auto, a-lat, yaw-rate, xy or fused")
    })
}

/// `--fit-shape auto|half-ellipses|combined`: every case's envelope shape instead of the
/// default (auto).
fn fit_shape_arg() -> Option<lapmcap::envelope::ShapeKind> {
    arg_value("--fit-shape").map(|s| {
        lapmcap::envelope::ShapeKind::named(&s)
            .unwrap_or_else(|| panic!("--fit-shape: auto, half-ellipses or combined, not {s}"))
    })
}

/// `--fit-bounds combined`: every case's fit with the combined floor on the normalised
/// radius (`FitBounds::combined`) on top of the default bounds.
fn combined_floor() -> bool {
    match arg_value("--fit-bounds").as_deref() {
        None | Some("physical") => false,
        Some("combined") => true,
        Some(other) => panic!("--fit-bounds: physical or combined, not {other}"),
    }
}

/// `--fit-loss NAME`: every case's fit loss (the defaults' weights and σ).
fn fit_loss_arg() -> Option<lapmcap::envelope::fit::Loss> {
    use lapmcap::envelope::fit::{Loss, DEFAULT_INSIDE_WEIGHT};
    let weight = arg_value("--inside-weight").map(|w| {
        w.parse::<f64>()
            .expect("--inside-weight: a number in (0, 1]")
    });
    let name = arg_value("--fit-loss").or_else(|| weight.map(|_| "screened".to_string()))?;
    Some(
        Loss::named(&name, weight.unwrap_or(DEFAULT_INSIDE_WEIGHT))
            .unwrap_or_else(|| panic!("--fit-loss: one of {:?}, not {name}", Loss::NAMES)),
    )
}

/// The value after the command-line flag `name`, if given.
fn arg_value(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    let i = args.iter().position(|a| a == name)?;
    args.get(i + 1).cloned()
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:+.2}", 100.0 * x)
    } else {
        "-".into()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let only = arg_value("--only");
    let json = arg_value("--json").map(PathBuf::from);
    let dir = std::env::temp_dir().join(format!("lapmcap-fidelity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let shared = shared();

    let mut tracks = vec![
        SimTrack::load(&repo().join("fixtures/tracks/lapmcap-gp.toml"))
            .expect("fixtures/tracks/lapmcap-gp.toml"),
    ];
    if !quick {
        if let Some(sh) = &shared {
            for name in ["Spa", "Budapest", "Silverstone"] {
                let csv = sh.join("data/tracks/racelines").join(format!("{name}.csv"));
                match Polyline::from_csv(&csv) {
                    Ok(p) => tracks.push(SimTrack::from_polyline(name, &p)),
                    Err(e) => eprintln!("fidelity: {name} left out: {e}"),
                }
            }
        }
    }
    let cars = [
        ("f1", Vehicle::f1_hybrid(), sim::default_envelope()),
        (
            "gt",
            Vehicle::simple_gt(),
            lapmcap::envelope::synth::REFERENCE_ENVELOPE,
        ),
    ];
    let mut cases = Vec::new();
    for track in &tracks {
        for (car_name, car, env) in &cars {
            for (driver_name, driver) in
                [("limit", DriverOptions::default()), ("real", real_driver())]
            {
                // GPS only without a throttle on two circuits (the throttle derived).
                let bare = ["lapmcap-gp", "Silverstone"].contains(&track.name.as_str());
                // ... and GPS only at a logger's 10 Hz there.
                for (gps_only, no_throttle, logger_rates) in [
                    (false, false, false),
                    (true, false, false),
                    (true, true, false),
                    (true, false, true),
                ] {
                    if (no_throttle || logger_rates) && !bare {
                        continue;
                    }
                    cases.push(SimCase {
                        name: format!(
                            "{}/{car_name}/{driver_name}/{}",
                            track.name,
                            match (gps_only, no_throttle, logger_rates) {
                                (false, _, _) => "all",
                                (true, _, true) => "gps10",
                                (true, false, _) => "gps",
                                (true, true, _) => "gps-nothr",
                            }
                        ),
                        track: track.clone(),
                        car: car.clone(),
                        envelope: *env,
                        driver,
                        gps_only,
                        no_throttle,
                        logger_rates,
                    });
                }
            }
        }
    }

    println!("simulated laps (errors in %; P1 against the measured lap and against P1 of the true car and envelope)");
    println!(
        "{:<28} {:>6} {:>8} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8}  curvature / a_long",
        "case", "γ rms", "a_lat,mx", "r+", "r-", "P/m", "cd0/m", "P1-meas", "P1-true", "ρ"
    );
    let mut sim_rows = Vec::new();
    for c in cases
        .iter()
        .filter(|c| only.as_ref().is_none_or(|o| c.name.contains(o.as_str())))
    {
        let r = run_sim(c, &dir);
        println!(
            "{:<28} {:>6.2} {:>8.2} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8.3}  {} / {}{}",
            r.case,
            100.0 * r.gamma_rms_err,
            100.0 * r.a_lat_max_err,
            pct(r.r_pos_err),
            pct(r.r_neg_err),
            pct(r.p_per_m_err),
            pct(r.cd0_per_m_err),
            pct(r.p1_vs_measured),
            pct(r.p1_vs_truth_p1),
            r.rho,
            r.curvature,
            r.accel_long,
            r.error
                .as_ref()
                .map(|e| format!("  ERROR {e}"))
                .unwrap_or_default()
        );
        sim_rows.push(r);
    }
    let worst = |f: &dyn Fn(&SimRow) -> f64| {
        sim_rows
            .iter()
            .map(f)
            .filter(|x| x.is_finite())
            .map(f64::abs)
            .fold(0.0, f64::max)
    };
    println!(
        "worst: γ rms {:.2} %, a_lat,max {:.2} %, r+ {:.2} %, r- {:.2} %, P/m {:.2} %, cd0/m {:.2} %, P1-true {:.2} %; the combined shape on {} cases; {} of {} cases failed",
        100.0 * worst(&|r| r.gamma_rms_err),
        100.0 * worst(&|r| r.a_lat_max_err),
        100.0 * worst(&|r| r.r_pos_err),
        100.0 * worst(&|r| r.r_neg_err),
        100.0 * worst(&|r| r.p_per_m_err),
        100.0 * worst(&|r| r.cd0_per_m_err),
        100.0 * worst(&|r| r.p1_vs_truth_p1),
        sim_rows.iter().filter(|r| r.rho > 1.0).count(),
        sim_rows.iter().filter(|r| r.error.is_some()).count(),
        sim_rows.len()
    );

    let mut real_rows = Vec::new();
    match sample::motec_sample(&repo()) {
        Ok(p) => {
            for lap in 1..=4 {
                real_rows.push(run_real(
                    &format!("motec-sample1/lap{lap}"),
                    &p,
                    Some(lap),
                    10.0,
                    50,
                    0.15,
                ));
            }
        }
        Err(e) => eprintln!("fidelity: MoTeC Sample1.ld left out: {e}"),
    }
    if let Some(sh) = &shared {
        let real = sh.join("data/real");
        let known: serde_json::Value = std::fs::read(real.join("laps.json"))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default();
        if let Some(files) = known.as_object() {
            for name in files.keys() {
                real_rows.push(run_real(name, &real.join(name), None, 5.0, 40, 0.2));
            }
        }
    }
    println!();
    println!("real laps (car identified from the log; q95 normalised radius per band, * outside the acceptance)");
    for r in &real_rows {
        let bands: Vec<String> = r
            .bands
            .iter()
            .map(|(lo, n, q)| {
                let w = if r.case.starts_with("motec") {
                    10.0
                } else {
                    5.0
                };
                let tol = if r.case.starts_with("motec") {
                    0.15
                } else {
                    0.2
                };
                format!(
                    "{lo:.0}-{:.0}:{q:.2}{}({n})",
                    lo + w,
                    if (q - 1.0).abs() > tol { "*" } else { "" }
                )
            })
            .collect();
        println!(
            "{:<46} measured {:>8.3} s  P1 {:>6}  P3 {:>6}  ρ {:.3}  {}{}",
            r.case,
            r.measured_s,
            pct(r.p1_vs_measured),
            pct(r.p3_vs_measured),
            r.rho,
            bands.join(" "),
            r.error
                .as_ref()
                .map(|e| format!("  ERROR {e}"))
                .unwrap_or_default()
        );
    }
    if let Some(p) = json {
        let v = serde_json::json!({ "simulated": sim_rows, "real": real_rows });
        std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    if std::env::args().any(|a| a == "--keep") {
        eprintln!(
            "fidelity: the simulated sessions are kept in {}",
            dir.display()
        );
    } else {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
