//! Real driving, real cars (issue 12): the grip-limited set, the envelope, the curvature
//! and the identified car on laps that break the paper's assumptions.
//!
//! - Simulated laps with the truth known (the GT car of `fixtures/vehicles/simple-gt.toml`
//!   on the repository's GP circuit, sensor noise, a throttle sensor saturating at 0.985,
//!   lift-and-coast before braking zones, 20 % of the distance driven at 75 % of the grip):
//!   the combined rule against the paper's throttle rule, the identified car against the
//!   true one, Problem 1 with both. These need nothing outside the repository.
//! - The real MoTeC lap (`Sample1.ld` of the motec-i2 package, converted in memory): every
//!   complete lap with the car identified from the log.
//! - Sign conventions broken in the map, for the session and for one lap, refused with
//!   the fix; a heading that does not close, and `auto` / `--close-heading`.

use crate::common;
use crate::logger_util::sample1;

use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::envelope::Envelope;
use lapmcap::ingest::{ChannelMap, Signal};
use lapmcap::lap::{CurvatureOptions, CurvatureSource, GripOptions, GripRule, TableOptions};
use lapmcap::numeric::stats::quantile;
use lapmcap::ocp::{self, Problem, SolveOptions};
use lapmcap::sim::{self, DriverOptions, SimOptions, SimTrack};
use lapmcap::study::{Input, NoProgress, Study, StudyOptions};
use lapmcap::vehicle::identify::IdentifyOptions;
use lapmcap::vehicle::Vehicle;
use lapmcap::Error;

const T0: u64 = 1_700_000_000_000_000_000;

/// The GT car's true envelope (a_lat,max 13–21 m/s² over 20–80 m/s).
fn gt_envelope() -> Envelope {
    lapmcap::envelope::synth::REFERENCE_ENVELOPE
}

/// The driver of the acceptance: not at the limit on a fifth of the lap, lifting 80 m
/// before braking zones, a throttle sensor reading at most 0.985 (± 0.002 noise).
fn real_driver() -> DriverOptions {
    DriverOptions {
        inside_fraction: 0.2,
        inside_grip: 0.75,
        lift_and_coast_m: 80.0,
        throttle_saturation: 0.985,
        throttle_noise: 0.002,
    }
}

/// A simulated GT session on the GP circuit written as canonical MCAP.
fn gt_session(dir: &Path, name: &str, driver: DriverOptions) -> (PathBuf, sim::Session) {
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let opts = SimOptions {
        envelope: gt_envelope(),
        laps: 3,
        seed: 12,
        grip_spread: 0.0,
        driver,
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &Vehicle::simple_gt(), &opts).unwrap();
    let path = dir.join(name);
    sim::write::write_mcap(&path, &session, sim::write::Layout::Canonical, T0).unwrap();
    (path, session)
}

fn study(path: &Path, opts: &StudyOptions) -> lapmcap::Result<Study> {
    Study::run(&Input::open(path).unwrap(), opts, &NoProgress)
}

/// Largest |a_lat,max(v) / truth − 1| over the fit's speed range, and the r± errors.
fn envelope_errors(s: &Study, truth: &Envelope) -> (f64, f64, f64) {
    let e = s.envelope.envelope;
    let f = s.envelope.fit.as_ref().unwrap();
    let worst = (0..=100)
        .map(|k| f.v_min + (f.v_max - f.v_min) * k as f64 / 100.0)
        .map(|v| (e.a_lat_max(v) / truth.a_lat_max(v) - 1.0).abs())
        .fold(0.0, f64::max);
    (
        worst,
        e.r_pos / truth.r_pos - 1.0,
        e.r_neg / truth.r_neg - 1.0,
    )
}

#[test]
fn simulated_real_driving_recovers_the_envelope_the_car_and_problem_1() {
    let dir = common::tmp("real_driving_sim");
    let (path, session) = gt_session(&dir, "gt.mcap", real_driver());
    let truth = gt_envelope();
    let gt = Vehicle::simple_gt();
    println!(
        "simulated: {:.1} % of the samples inside the limit, {:.1} % coasting",
        100.0 * session.truth.inside_share,
        100.0 * session.truth.coast_share
    );
    assert!((session.truth.inside_share - 0.2).abs() < 0.05);
    assert!(session.truth.coast_share > 0.03);
    let base = StudyOptions {
        vehicle: gt.clone(),
        identify: Some(IdentifyOptions::default()),
        ..StudyOptions::default()
    };
    let new = study(&path, &base).unwrap();
    let throttle_rule = StudyOptions {
        table: TableOptions {
            grip: GripOptions {
                rule: GripRule::Throttle,
                ..GripOptions::default()
            },
            ..TableOptions::default()
        },
        ..base.clone()
    };
    // The paper's throttle rule with the asymmetric loss, which keeps every point it is
    // given: the stretches driven inside the limit pull the envelope in.
    let mut asymmetric = throttle_rule.clone();
    asymmetric.envelope.fit.loss = lapmcap::envelope::fit::Loss::Asymmetric {
        inside_weight: lapmcap::envelope::fit::DEFAULT_INSIDE_WEIGHT,
    };
    let paper = study(&path, &asymmetric).unwrap();
    // The default (screened) loss leaves those stretches out itself, so the throttle
    // rule alone holds with it. Measured: a_lat,max 0.16 %, r+ +0.85 %, r- +0.53 %.
    let screened = study(&path, &throttle_rule).unwrap();
    let (a_s, rp_s, rn_s) = envelope_errors(&screened, &truth);
    println!(
        "throttle rule, screened loss: a_lat,max within {:.2} %, r+ {:+.2} %, r- {:+.2} %",
        100.0 * a_s,
        100.0 * rp_s,
        100.0 * rn_s
    );
    assert!(
        a_s < 0.005 && rp_s.abs() < 0.012 && rn_s.abs() < 0.01,
        "throttle rule, screened: {a_s} {rp_s} {rn_s}"
    );
    let (a_new, rp_new, rn_new) = envelope_errors(&new, &truth);
    let (a_old, rp_old, rn_old) = envelope_errors(&paper, &truth);
    for (name, s, (a, rp, rn)) in [
        ("combined", &new, (a_new, rp_new, rn_new)),
        (
            "throttle (asymmetric loss)",
            &paper,
            (a_old, rp_old, rn_old),
        ),
    ] {
        println!(
            "{name:>8} rule: {} GL samples; a_lat,max within {:.2} % of the truth over {:.1}..{:.1} m/s, r+ {:+.2} %, r- {:+.2} %; {}",
            s.table.gl_samples.len(),
            100.0 * a,
            s.envelope.fit.as_ref().unwrap().v_min,
            s.envelope.fit.as_ref().unwrap().v_max,
            100.0 * rp,
            100.0 * rn,
            s.table.grip.summary()
        );
    }
    // The new rules hold the acceptance; the throttle rule alone with the asymmetric loss
    // misses it. Reached: a_lat,max 0.25 %, r⁺ +0.90 %, r⁻ +0.59 % (issue 21's
    // acceptance: 1 % and 1.5 %); the bounds leave about half again as margin.
    assert!(a_new < 0.004, "a_lat,max {a_new}");
    assert!(
        rp_new.abs() < 0.0135 && rn_new.abs() < 0.009,
        "r± {rp_new} {rn_new}"
    );
    assert!(
        a_old > 0.03 || rp_old.abs() > 0.05 || rn_old.abs() > 0.05,
        "the throttle rule alone with the asymmetric loss should miss"
    );
    assert!(a_old > a_new && rp_old.abs() > rp_new.abs());
    // The throttle sensor's wide-open reading is found, not assumed.
    let cal = &new.table.grip.throttle;
    assert!((cal.full_throttle - 0.985).abs() < 0.002, "{cal:?}");
    let g = &new.table.grip;
    assert!(g.transient > 0 && g.inside_boundary > 0 && g.kept < g.throttle_rule);
    // The fit's verdict is one everywhere.
    let f = new.envelope.fit.as_ref().unwrap();
    assert_eq!(f.converged, f.termination.starts_with("converged"));

    // The identified car, per mass, against the truth.
    let id = new.identified.as_ref().unwrap();
    let p_true = session.truth.power_w / gt.chassis.mass_kg;
    let d_true = gt.chassis.drag_c0_ns2pm2 / gt.chassis.mass_kg;
    let (ep, ed) = (
        id.power_per_mass_wpkg / p_true - 1.0,
        id.drag_per_mass_1pm / d_true - 1.0,
    );
    println!(
        "identified: P/m {:.2} W/kg (truth {p_true:.2}, {:+.2} %), c_d0/m {:.4e} 1/m (truth {d_true:.4e}, {:+.2} %), c_roll {:.4} (truth {}), {}; full throttle {} of {} samples used, coasting {} of {}",
        id.power_per_mass_wpkg,
        100.0 * ep,
        id.drag_per_mass_1pm,
        100.0 * ed,
        id.roll_coeff,
        gt.chassis.roll_coeff,
        id.roll_source,
        id.full_throttle.used,
        id.full_throttle.samples,
        id.coasting.used,
        id.coasting.samples
    );
    // Reached: P/m +0.12 %, c_d0/m +0.36 % (acceptance 3 %).
    assert!(ep.abs() < 0.003 && ed.abs() < 0.006, "{ep} {ed}");
    assert_eq!(
        new.vehicle.chassis.mass_kg, 1000.0,
        "the stated default mass"
    );

    // Problem 1 with the identified car and the fitted envelope against Problem 1 with
    // the true car and the true envelope, on the same measured curvature.
    let p1_new = new.optimal.as_ref().unwrap().p1.lap_time_s;
    let p1_true = ocp::solve(
        &new.table.profile(),
        &gt,
        Problem::P1(truth),
        &SolveOptions::default(),
    )
    .unwrap()
    .lap_time_s;
    println!(
        "P1: {p1_new:.3} s identified car + fitted envelope, {p1_true:.3} s true car + true envelope ({:+.3} %); measured {:.3} s",
        100.0 * (p1_new / p1_true - 1.0),
        new.table.euler_time_s
    );
    // Reached: −0.10 %.
    assert!((p1_new / p1_true - 1.0).abs() < 0.0025);
}

#[test]
fn lap_times_depend_only_on_the_per_mass_values() {
    let dir = common::tmp("real_driving_mass");
    let (path, _) = gt_session(&dir, "gt.mcap", real_driver());
    let out = dir.join("car.toml");
    let run = |mass: Option<&str>, out: &Path| {
        let mut c = Command::new(common::bin());
        c.arg("identify").arg(&path).arg("-o").arg(out);
        if let Some(m) = mass {
            c.args(["--mass", m]);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = run(None, &out);
    assert!(text.contains("stated default 1000 kg"), "{text}");
    let heavy_path = dir.join("heavy.toml");
    run(Some("1650"), &heavy_path);
    let light = Vehicle::from_file(&out).unwrap();
    let heavy = Vehicle::from_file(&heavy_path).unwrap();
    let toml = std::fs::read_to_string(&out).unwrap();
    assert!(toml.contains("# Per mass: P/m =") && toml.contains("residual RMS"));
    let per_mass = |v: &Vehicle| {
        (
            v.peak_power_w() / v.chassis.mass_kg,
            v.chassis.drag_c0_ns2pm2 / v.chassis.mass_kg,
            v.chassis.roll_coeff,
        )
    };
    let (a, b) = (per_mass(&light), per_mass(&heavy));
    assert!((a.0 / b.0 - 1.0).abs() < 1e-12 && (a.1 / b.1 - 1.0).abs() < 1e-12 && a.2 == b.2);
    assert_eq!(heavy.chassis.mass_kg, 1650.0);
    let prof = crate::ocp_util::gp(10.0);
    let t = |v: &Vehicle| {
        ocp::solve(
            &prof,
            v,
            Problem::P1(gt_envelope()),
            &SolveOptions::default(),
        )
        .unwrap()
        .lap_time_s
    };
    let (tl, th) = (t(&light), t(&heavy));
    println!("P1 on the GP circuit: {tl:.6} s at 1000 kg, {th:.6} s at 1650 kg");
    assert!((tl / th - 1.0).abs() < 1e-6);
}

/// The canonical map with one signal's scale changed.
fn map_with(sig: Signal, scale: f64) -> (ChannelMap, String) {
    let mut m = ChannelMap::canonical();
    m.signals.get_mut(&sig).unwrap().scale = scale;
    (m, format!("canonical with [{}] scale = {scale}", sig.key()))
}

#[test]
fn a_flipped_lateral_acceleration_is_refused_with_the_fix() {
    let dir = common::tmp("real_driving_sign");
    let (path, mut session) = gt_session(&dir, "gt.mcap", DriverOptions::default());
    // The whole session flipped through the map.
    let opts = StudyOptions {
        vehicle: Vehicle::simple_gt(),
        map: Some(map_with(Signal::AccelLat, -1.0)),
        solve: false,
        ..StudyOptions::default()
    };
    match study(&path, &opts) {
        Err(Error::Check(msg)) => {
            println!("session: {msg}");
            // The map reads a_lat with scale −1: the fix puts it back to 1.
            assert!(msg.contains("fix: scale = 1 in [accel_lat]"), "{msg}");
        }
        other => panic!("not refused: {:?}", other.map(|s| s.lap.number)),
    }
    // The same through the CLI: exit code 1, one line naming the fix.
    let map = dir.join("flipped.toml");
    let mut toml = String::new();
    for (sig, scale) in [
        (Signal::Speed, 1.0),
        (Signal::AccelLong, 1.0),
        (Signal::AccelLat, -1.0),
        (Signal::Throttle, 1.0),
        (Signal::YawRate, 1.0),
        (Signal::Lap, 1.0),
    ] {
        toml += &format!(
            "[{}]\ntopic = \"/vehicle/telemetry\"\nfield = \"{}\"\nscale = {scale:?}\n\n",
            sig.key(),
            sig.canonical_field()
        );
    }
    std::fs::write(&map, toml).unwrap();
    let o = Command::new(common::bin())
        .arg("ingest")
        .arg(&path)
        .arg("--map")
        .arg(&map)
        .args(["--vehicle"])
        .arg(common::repo().join("fixtures/vehicles/simple-gt.toml"))
        .args(["--out-dir"])
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("fix: scale = 1 in [accel_lat]"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");

    // One lap flipped in the data: the session still passes, the lap does not.
    let start = session.truth.laps.iter().find(|l| l.number == 2).unwrap();
    let end = session.truth.laps.iter().find(|l| l.number == 3).unwrap();
    for s in session.samples.iter_mut() {
        if s.t_s >= start.start_time_s && s.t_s < end.start_time_s {
            s.accel_lat_mps2 = -s.accel_lat_mps2;
        }
    }
    let one = dir.join("one-lap-flipped.mcap");
    sim::write::write_mcap(&one, &session, sim::write::Layout::Canonical, T0).unwrap();
    let opts = StudyOptions {
        vehicle: Vehicle::simple_gt(),
        lap: Some(2),
        solve: false,
        ..StudyOptions::default()
    };
    match study(&one, &opts) {
        Err(Error::Check(msg)) => {
            println!("lap: {msg}");
            assert!(msg.contains("lap 2: map entry [accel_lat]") && msg.contains("fix: scale"));
        }
        other => panic!("lap 2 not refused: {:?}", other.map(|s| s.lap.number)),
    }
    let ok = study(
        &one,
        &StudyOptions {
            lap: Some(1),
            ..opts
        },
    )
    .unwrap();
    assert!(ok.lap_consistency.alat_yaw_sign_agreement.unwrap() > 0.9);
}

#[test]
fn the_curvature_source_that_closes_is_chosen_and_the_heading_can_be_closed() {
    let dir = common::tmp("real_driving_heading");
    let (path, _) = gt_session(&dir, "gt.mcap", DriverOptions::default());
    // A yaw-rate gyro that reads 8 % high.
    let hot = map_with(Signal::YawRate, 1.08);
    let run = |curvature: CurvatureOptions| {
        study(
            &path,
            &StudyOptions {
                vehicle: Vehicle::simple_gt(),
                map: Some(hot.clone()),
                table: TableOptions {
                    curvature,
                    ..TableOptions::default()
                },
                solve: false,
                ..StudyOptions::default()
            },
        )
        .unwrap()
    };
    let auto = run(CurvatureOptions::default());
    let c = &auto.table.curvature;
    for h in &c.closures {
        println!(
            "{:>9}: {:+.1}° ({:+.2} %)",
            h.source.to_string(),
            h.heading_change_deg,
            100.0 * h.closure_error
        );
    }
    println!("auto: {}", c.choice);
    let err = |s: CurvatureSource| {
        c.closures
            .iter()
            .find(|h| h.source == s)
            .unwrap()
            .closure_error
    };
    assert!((err(CurvatureSource::YawRate) - 0.08).abs() < 0.01);
    assert!(err(CurvatureSource::ALat).abs() < 0.01 && err(CurvatureSource::Xy).abs() < 0.02);
    assert_ne!(c.source, CurvatureSource::YawRate);
    assert_eq!(c.requested, CurvatureSource::Auto);
    assert!(c.chosen_closure().unwrap().closure_error.abs() < 0.01);
    // Yaw rate asked for: a note says the heading misses; closed, γ is scaled by 1/1.08.
    let yaw = run(CurvatureOptions {
        source: CurvatureSource::YawRate,
        ..CurvatureOptions::default()
    });
    assert!(yaw.warnings.iter().any(|w| w.contains("--close-heading")));
    let closed = run(CurvatureOptions {
        source: CurvatureSource::YawRate,
        close_heading: true,
        ..CurvatureOptions::default()
    });
    let t = &closed.table;
    let total: f64 = t.gamma_1pm.iter().sum::<f64>() * t.ds;
    println!(
        "closed: scale {:.4}, ∫γ ds = {:.4}°; g-g lateral axis: {}",
        t.curvature.heading_scale,
        total.to_degrees(),
        t.gl_lateral
    );
    assert!((total.abs() / std::f64::consts::TAU - 1.0).abs() < 1e-9);
    assert!((t.curvature.heading_scale * 1.08 - 1.0).abs() < 0.01);
}

/// The 95th percentile of −a over the samples of `t` in [lo, hi) m/s.
fn braking_q95(t: &lapmcap::lap::LapTable, a: &[f64], lo: f64, hi: f64) -> f64 {
    quantile(
        t.v_mps
            .iter()
            .zip(a)
            .filter(|(v, _)| **v >= lo && **v < hi)
            .map(|(_, a)| -a),
        0.95,
    )
    .unwrap()
}

#[test]
fn real_motec_laps_with_the_car_identified_from_the_log() {
    let path = sample1();
    let input = Input::open(&path).unwrap();
    let base = StudyOptions {
        identify: Some(IdentifyOptions::default()),
        ..StudyOptions::default()
    };
    for lap in 1..=4 {
        let s = Study::run(
            &input,
            &StudyOptions {
                lap: Some(lap),
                ..base.clone()
            },
            &NoProgress,
        )
        .unwrap();
        let t = &s.table;
        let c = &t.curvature;
        let closure = c.chosen_closure().unwrap().closure_error;
        let o = s.optimal.as_ref().unwrap();
        let (p1, p3) = (
            o.p1.lap_time_s / t.euler_time_s - 1.0,
            o.p3.lap_time_s / t.euler_time_s - 1.0,
        );
        let env = s.envelope.envelope;
        println!(
            "lap {lap}: curvature {} ({}), longitudinal {}; envelope a_lat,max {:.2}..{:.2} m/s², r+ {:.3}, r- {:.3}; P1 {:+.2} %, P3 {:+.2} % vs measured {:.3} s",
            c.source,
            c.choice,
            t.accel_long.source,
            env.a_lat_max(15.0),
            env.a_lat_max(68.0),
            env.r_pos,
            env.r_neg,
            100.0 * p1,
            100.0 * p3,
            t.euler_time_s
        );
        // The car shows no downforce the held-out stretches confirm: a constant a_lat,max
        // (the quadratic's held-out loss is not 1 % lower).
        let choice = s.envelope.fit.as_ref().and_then(|f| f.speed_choice.clone());
        let choice = choice.unwrap_or_else(|| panic!("lap {lap}: no held-out choice"));
        println!("  speed model held out: {:?}", choice.scores);
        assert_eq!(
            choice.chosen,
            lapmcap::envelope::SpeedKind::Constant,
            "lap {lap}"
        );
        assert!(env.c1 == 0.0 && env.c2 == 0.0, "lap {lap}: {env:?}");
        // The heading of the chosen source closes within 3 %.
        assert_eq!(c.source, CurvatureSource::YawRate);
        assert!(closure.abs() < 0.03, "lap {lap}: closure {closure}");
        // Band by band against the lap's grip-limited samples.
        let mut cornering_max: f64 = 0.0;
        for b in &s.envelope.check.bands {
            println!(
                "  {:.0}–{:.0} m/s: {} points ({} cornering): a_lat,max / q95|a_lat| = {:.2}, braking limit / q95 braking = {}",
                b.stats.v_lo_mps,
                b.stats.v_hi_mps,
                b.stats.points,
                b.stats.cornering_points,
                b.lateral_ratio,
                b.braking_ratio.map(|r| format!("{r:.2}")).unwrap_or("-".into())
            );
            // Never below the data's cornering by more than the fit's 10 % margin.
            assert!(b.lateral_ratio > 0.9 - 1e-6, "lap {lap}: {b:?}");
            cornering_max = cornering_max.max(b.stats.a_lat_q95_mps2);
        }
        for w in &s.envelope.check.warnings {
            println!("  warning: {w}");
        }
        // Within 15 % in the bands where the lap corners hardest, and every band more
        // than 15 % above its |a_lat| is named in a warning.
        for b in &s.envelope.check.bands {
            let band = format!("{:.0}–{:.0} m/s", b.stats.v_lo_mps, b.stats.v_hi_mps);
            if b.stats.a_lat_q95_mps2 >= 0.9 * cornering_max {
                assert!((b.lateral_ratio - 1.0).abs() < 0.15, "lap {lap} {band}");
            }
            let cornering = b.stats.cornering_points as f64 / b.stats.points as f64;
            if b.lateral_ratio > 1.15 && cornering < 0.2 {
                assert!(
                    s.envelope.check.warnings.iter().any(|w| w.contains(&band)),
                    "lap {lap} {band} not warned"
                );
            }
        }
        // Braking at the top speed band against the measured braking there.
        let top = (t.v_mps.iter().cloned().fold(0.0, f64::max) / 10.0).floor() * 10.0;
        // The car's deceleration on the g-g plane's longitudinal axis: a_p − F_d/m.
        let decel: Vec<f64> = (0..t.n())
            .map(|k| {
                t.a_p_mps2[k]
                    - s.vehicle
                        .drag_force(t.v_mps[k], t.gamma_1pm[k], t.slope_rad[k])
                        / s.vehicle.chassis.mass_kg
            })
            .collect();
        let measured = braking_q95(t, &decel, top, top + 10.0);
        let limit = env.r_neg * env.a_lat_max(top + 5.0);
        println!("  braking at {top:.0}–{:.0} m/s: limit {limit:.2} m/s², measured q95 {measured:.2} m/s²", top + 10.0);
        assert!(limit >= 0.7 * measured, "lap {lap}");
        // The identified car: P1 faster than the lap by at most 4 %, P3 within −3..+1 %.
        assert!((-0.04..=0.0).contains(&p1), "lap {lap}: P1 {p1}");
        assert!((-0.03..=0.01).contains(&p3), "lap {lap}: P3 {p3}");
    }
}

/// The MoTeC GT lap studied with the default F1 vehicle file: Problem 3 keeps the measured
/// speed on the grip-limited nodes, so its 6 % gain is the vehicle file's power, and it is
/// said (a warning, exit 0); with the identified car there is no such warning.
#[test]
fn a_vehicle_file_that_does_not_fit_the_car_is_named() {
    let dir = common::tmp("real_driving_wrong_car");
    let run = |extra: &[&str]| {
        Command::new(common::bin())
            .arg("ingest")
            .arg(sample1())
            .args(["--lap", "2", "--quiet", "--out-dir"])
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("the optimal lap of Problem 3")
            && err.contains("faster than the measured lap")
            && err.contains("the vehicle file 'f1-hybrid'")
            && err.contains("--identify-vehicle"),
        "{err}"
    );
    let o = run(&["--identify-vehicle"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("faster than the measured lap"), "{err}");
}

/// A lap timer's file (speed and x/y only: no throttle, brake or accelerations) of the F1
/// car driven as a real driver drives it, at Silverstone (the shared racing line). The
/// throttle is the stand-in of the power the car puts down, and full throttle must mean
/// full power: the stand-in once divided the tractive power by the power left over for
/// accelerating, read part throttle as full where drag is large, and identified P/m 24 %
/// and c_d0/m 34 % low on this session (issue 21). Measured now: P/m +0.05 %, c_d0/m +0.08 %.
#[test]
fn a_lap_timer_file_without_throttle_identifies_the_f1_car_driven_as_real_drivers_do() {
    use lapmcap::lap::curvature::Polyline;
    let test = "a_lap_timer_file_without_throttle_identifies_the_f1_car_driven_as_real_drivers_do";
    let Some(shared) = common::shared(test) else {
        return;
    };
    let poly = Polyline::from_csv(&shared.join("data/tracks/racelines/Silverstone.csv")).unwrap();
    let track = SimTrack::from_polyline("Silverstone", &poly);
    let car = Vehicle::f1_hybrid();
    let opts = SimOptions {
        envelope: sim::default_envelope(),
        laps: 3,
        seed: 21,
        driver: real_driver(),
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &car, &opts).unwrap();
    let dir = common::tmp("real_driving_lap_timer");
    let path = dir.join("silverstone-gps.mcap");
    sim::write::write_mcap(&path, &session, sim::write::Layout::Canonical, T0).unwrap();
    let mut map = ChannelMap::canonical();
    for s in [
        Signal::AccelLong,
        Signal::AccelLat,
        Signal::YawRate,
        Signal::Throttle,
        Signal::Brake,
    ] {
        map.signals.remove(&s);
    }
    let s = study(
        &path,
        &StudyOptions {
            map: Some((map, "a lap timer's".into())),
            vehicle: car.clone(),
            identify: Some(IdentifyOptions::default()),
            ..StudyOptions::default()
        },
    )
    .unwrap();
    let id = s.identified.as_ref().unwrap();
    let c = &car.chassis;
    let p_err = id.power_per_mass_wpkg / (session.truth.power_w / c.mass_kg) - 1.0;
    let d_err = id.drag_per_mass_1pm / (c.drag_c0_ns2pm2 / c.mass_kg) - 1.0;
    assert!(
        p_err.abs() < 0.005 && d_err.abs() < 0.005,
        "P/m {:+.2} %, c_d0/m {:+.2} %",
        100.0 * p_err,
        100.0 * d_err
    );
}

/// Per 10 m/s band with at least 50 grip-limited nodes of `t`: (band's lower speed, the
/// 95th percentile of those nodes' normalised radius under `e`), as issue 21 reads it.
fn node_radius_bands(t: &lapmcap::lap::LapTable, e: &Envelope) -> Vec<(f64, f64)> {
    let opts = lapmcap::envelope::CheckOptions {
        band_mps: 10.0,
        min_points: 50,
        ..Default::default()
    };
    lapmcap::envelope::check_envelope(e, &t.grip_limited_nodes(), &opts)
        .bands
        .iter()
        .map(|b| (b.stats.v_lo_mps, b.radius_q95))
        .collect()
}

#[test]
fn the_combined_floor_holds_the_motec_corner_exits_and_speeds_p1_up() {
    // The real MoTeC laps corner and drive at once at 20–30 m/s beyond the half-ellipses
    // through their pure limits: the default fit leaves 5 % of those nodes 20 % outside
    // (lap 1). `--fit-bounds combined` holds every band's 95th percentile at
    // 1/(1 − 0.1) of the grip-limited samples; Problem 1 then gains from the larger r⁺.
    // The floor is a bound on the half-ellipses: both fits keep them.
    let input = Input::open(&sample1()).unwrap();
    let mut base = StudyOptions {
        identify: Some(IdentifyOptions::default()),
        ..StudyOptions::default()
    };
    base.envelope.fit.shape = lapmcap::envelope::ShapeKind::HalfEllipses;
    let mut combined = base.clone();
    combined.envelope.fit.bounds.combined = true;
    let mut worst_default: f64 = 0.0;
    for lap in 1..=4 {
        let run = |o: &StudyOptions| {
            let s = Study::run(
                &input,
                &StudyOptions {
                    lap: Some(lap),
                    ..o.clone()
                },
                &NoProgress,
            )
            .unwrap();
            let p1 = s.optimal.as_ref().unwrap().p1.lap_time_s / s.table.euler_time_s - 1.0;
            (node_radius_bands(&s.table, &s.envelope.envelope), p1, s)
        };
        let (plain, p1_plain, _) = run(&base);
        let (held, p1_held, s) = run(&combined);
        println!("lap {lap}: default bands {plain:.3?}, P1 {:+.2} %; combined bands {held:.3?}, P1 {:+.2} %", 100.0 * p1_plain, 100.0 * p1_held);
        worst_default = plain.iter().map(|b| b.1).fold(worst_default, f64::max);
        // Reached: at most 1.105 (lap 1, 20–30 m/s) on the nodes.
        for (lo, q) in &held {
            assert!(*q < 1.12, "lap {lap} {lo} m/s: {q}");
        }
        let fit = s.envelope.fit.as_ref().unwrap();
        assert!(
            fit.active_bounds
                .iter()
                .any(|b| b.starts_with("combined floor")),
            "lap {lap}: {:?}",
            fit.active_bounds
        );
        // Reached: −3.60 / −3.75 / −5.26 / −4.32 % against the default's −2.25 / −2.68 /
        // −2.90 / −3.40 %.
        assert!(
            p1_held < p1_plain - 0.009,
            "lap {lap}: {p1_held} vs {p1_plain}"
        );
    }
    // Reached: 1.203 (lap 1, 20–30 m/s).
    assert!(worst_default > 1.19, "{worst_default}");
}

#[test]
fn the_motec_laps_choose_their_shape_by_held_out_loss_and_p1_stays_in_its_window() {
    // Issue 21: the combined shape only where the lap's data say so. Lap 2 reaches past
    // the half-ellipses through its pure limits on every stretch (held-out loss 11.3 %
    // lower with the box ∩ ellipse, its boundary 2.00 m/s² out against the points' noise
    // of 0.95 m/s²). Lap 1's held-out loss is 8.1 % lower, but ρ = 1.040 moves the
    // boundary 0.41 m/s², within twice its noise of 0.93 m/s²; laps 3 and 4 reach past
    // only in some corners (held-out loss 1.0 % and 2.1 % higher). Those three keep the
    // paper's shape. Problem 1 with the identified car stays within [−4 %, 0] of each lap.
    let input = Input::open(&sample1()).unwrap();
    let opts = StudyOptions {
        identify: Some(IdentifyOptions::default()),
        ..StudyOptions::default()
    };
    // Reached: ρ 1 / 1.179 / 1 / 1; P1 −2.25 / −3.67 / −2.90 / −3.40 %.
    for (lap, rho) in [(1, 1.0), (2, 1.179), (3, 1.0), (4, 1.0)] {
        let s = Study::run(
            &input,
            &StudyOptions {
                lap: Some(lap),
                ..opts.clone()
            },
            &NoProgress,
        )
        .unwrap();
        let e = s.envelope.envelope;
        let choice = s
            .envelope
            .fit
            .as_ref()
            .unwrap()
            .shape_choice
            .clone()
            .unwrap();
        let p1 = s.optimal.as_ref().unwrap().p1.lap_time_s / s.table.euler_time_s - 1.0;
        println!(
            "lap {lap}: {}, held-out gain {:.3}, P1 {:+.2} %",
            e.shape_name(),
            choice.held_out_gain,
            100.0 * p1
        );
        assert_eq!(choice.chosen, rho > 1.0, "lap {lap}: {choice:?}");
        assert!((e.rho - rho).abs() < 0.005, "lap {lap}: ρ {}", e.rho);
        assert!((-0.04..0.0).contains(&p1), "lap {lap}: P1 {p1}");
        assert!(s.optimal.as_ref().unwrap().p1.solver.max_relaxation_gap < 1e-6);
    }
}
