//! Acceptance of the envelope identification (issue 3): parameter recovery on noise-free
//! and on noisy points with off-limit "fast transitions", the objective against the
//! independent scipy reference (`scripts/ref_fit.py`), κ recovery, fit evidence tables
//! and the `lapmcap fit` command.

use crate::common;

use std::process::Command;

use lapmcap::envelope::synth::{sample_points, SynthOptions, REFERENCE_ENVELOPE};
use lapmcap::envelope::{
    fit, fit_evidence, fit_kappa, objective, read_envelope_json, write_gl_csv, Envelope,
    EvidenceOptions, FitOptions, FitReport, KappaOptions,
};

/// Relative errors of (c1, c2, c3, r⁺, r⁻), printed as a table line.
fn errors(label: &str, got: &Envelope, want: &Envelope) -> [f64; 5] {
    let e = [
        got.c1 / want.c1 - 1.0,
        got.c2 / want.c2 - 1.0,
        got.c3 / want.c3 - 1.0,
        got.r_pos / want.r_pos - 1.0,
        got.r_neg / want.r_neg - 1.0,
    ];
    println!(
        "{label}: relative errors c1 {:+.2e}  c2 {:+.2e}  c3 {:+.2e}  r+ {:+.2e}  r- {:+.2e}",
        e[0], e[1], e[2], e[3], e[4]
    );
    e
}

fn print_report(label: &str, r: &FitReport) {
    println!(
        "{label}: objective {:.9} (initial {:.6}), {} runs, {} iterations, {} evaluations, {}, converged {}",
        r.objective,
        r.initial_objective,
        r.starts.len(),
        r.iterations,
        r.evaluations,
        r.termination,
        r.converged
    );
}

fn noisy_points(n: usize, seed: u64) -> Vec<lapmcap::envelope::GlPoint> {
    sample_points(
        &REFERENCE_ENVELOPE,
        &SynthOptions {
            n,
            noise_sigma: 0.3,
            inside_fraction: 0.1,
            seed,
            ..SynthOptions::default()
        },
    )
}

#[test]
fn noise_free_points_recover_every_parameter_within_half_a_percent() {
    let pts = sample_points(
        &REFERENCE_ENVELOPE,
        &SynthOptions {
            n: 2000,
            ..SynthOptions::default()
        },
    );
    let r = fit(&pts, &FitOptions::default()).unwrap();
    print_report("noise-free", &r);
    let e = errors("noise-free", &r.envelope, &REFERENCE_ENVELOPE);
    assert!(r.converged);
    for (name, err) in ["c1", "c2", "c3", "r+", "r-"].iter().zip(e) {
        assert!(err.abs() < 5e-3, "{name}: {err:+.3e}");
    }
}

/// Largest relative error of a_lat,max(v) over the speed range 20–85 m/s.
fn a_lat_max_error(got: &Envelope, want: &Envelope) -> f64 {
    (0..=65)
        .map(|k| 20.0 + k as f64)
        .map(|v| (got.a_lat_max(v) / want.a_lat_max(v) - 1.0).abs())
        .fold(0.0, f64::max)
}

/// Asserts each error within `bound` (relative), naming the parameter.
fn assert_within(label: &str, e: &[f64; 5], bound: [f64; 5]) {
    for ((name, err), b) in ["c1", "c2", "c3", "r+", "r-"].iter().zip(e).zip(bound) {
        assert!(err.abs() < b, "{label}: {name} {err:+.3e}, bound ±{b:.1e}");
    }
}

/// σ = 0.3 m/s² on both axes and 10 % fast-transition points inside, 5,000 points (a lap's
/// grip-limited set), the paper's fit. The bounds are the accuracy reached (seed 7, a
/// deterministic fit) with about half again as margin: c1 −1.13 %, c3 −0.66 %, r⁺
/// −0.77 %, r⁻ −0.11 %, a_lat,max(v) 0.34 % at worst over 20–85 m/s.
/// c2 alone is printed, not asserted: with c2·v only 0.4–1.7 of 13–22 m/s² and the
/// monomials v², v, 1 nearly collinear over 20–85 m/s, its statistical spread at this
/// sample size is ~10–20 % (12 seeds: rms 11 %), and the scipy reference lands on the
/// same c2 (see objective_matches_the_scipy_reference). Every parameter including c2 is
/// checked where the data determine it, in many_noisy_points_recover_every_parameter.
#[test]
fn noisy_points_with_fast_transitions_recover_the_envelope() {
    let pts = noisy_points(5000, 7);
    let r = fit(&pts, &FitOptions::paper()).unwrap();
    let at_truth = objective(&REFERENCE_ENVELOPE, &pts);
    print_report("noisy", &r);
    println!("noisy: objective at the true parameters {at_truth:.9}");
    let e = errors("noisy", &r.envelope, &REFERENCE_ENVELOPE);
    let ea = a_lat_max_error(&r.envelope, &REFERENCE_ENVELOPE);
    println!("noisy: largest a_lat,max(v) error over 20..85 m/s {ea:.2e}");
    assert!(r.converged);
    // c2 unbounded (see above).
    assert_within("noisy", &e, [0.017, f64::INFINITY, 0.01, 0.012, 0.002]);
    assert!(ea < 0.005, "a_lat,max error {ea}");
    assert!(r.objective <= at_truth, "{} > {at_truth}", r.objective);
}

/// With enough points for the data to pin c2 down (100,000: its spread is then ~2–3 %),
/// every parameter of the noisy, contaminated set is recovered. Reached (seed 3): c1
/// −0.025 %, c2 +0.63 %, c3 −0.23 %, r⁺ −0.50 %, r⁻ −0.12 %; the bounds leave about half
/// again as margin.
#[test]
fn many_noisy_points_recover_every_parameter() {
    let pts = noisy_points(100_000, 3);
    let r = fit(&pts, &FitOptions::paper()).unwrap();
    let at_truth = objective(&REFERENCE_ENVELOPE, &pts);
    print_report("noisy 100k", &r);
    println!("noisy 100k: objective at the true parameters {at_truth:.6}");
    let e = errors("noisy 100k", &r.envelope, &REFERENCE_ENVELOPE);
    assert!(r.converged);
    assert_within("noisy 100k", &e, [0.001, 0.01, 0.0035, 0.0075, 0.002]);
    assert!(r.objective <= at_truth);
}

#[test]
fn fit_starting_from_a_far_guess_finds_the_same_optimum() {
    let pts = noisy_points(1500, 11);
    let base = fit(&pts, &FitOptions::paper()).unwrap();
    let far = Envelope {
        c1: 0.0,
        c2: 0.0,
        c3: 20.0,
        r_pos: 1.0,
        r_neg: 1.0,
        rho: 1.0,
    };
    let r = fit(
        &pts,
        &FitOptions {
            initial: Some(far),
            ..FitOptions::paper()
        },
    )
    .unwrap();
    print_report("far start", &r);
    assert!(
        (r.objective - base.objective).abs() <= 1e-6 * base.objective,
        "{} vs {}",
        r.objective,
        base.objective
    );
}

#[test]
fn objective_matches_the_scipy_reference() {
    let Some(py) = common::python("objective_matches_the_scipy_reference") else {
        return;
    };
    let dir = common::tmp("scipy-ref");
    let pts = noisy_points(2000, 7);
    let csv = dir.join("gl.csv");
    write_gl_csv(&csv, &pts).unwrap();
    let rust = fit(&pts, &FitOptions::paper()).unwrap();
    let out = Command::new(&py)
        .arg(common::repo().join("scripts").join("ref_fit.py"))
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ref_fit.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scipy_obj = j["objective"].as_f64().unwrap();
    let scipy_env = Envelope {
        c1: j["c1"].as_f64().unwrap(),
        c2: j["c2"].as_f64().unwrap(),
        c3: j["c3"].as_f64().unwrap(),
        r_pos: j["r_pos"].as_f64().unwrap(),
        r_neg: j["r_neg"].as_f64().unwrap(),
        rho: 1.0,
    };
    println!(
        "objective: lapmcap {:.9}  scipy {:.9}  (lapmcap/scipy − 1 = {:+.3e}; scipy: {} runs, {} evaluations)",
        rust.objective,
        scipy_obj,
        rust.objective / scipy_obj - 1.0,
        j["runs"],
        j["nfev"]
    );
    errors("scipy vs truth", &scipy_env, &REFERENCE_ENVELOPE);
    errors("lapmcap vs truth", &rust.envelope, &REFERENCE_ENVELOPE);
    assert!(rust.objective <= scipy_obj * (1.0 + 1e-3));
    // The two exact distances agree: Rust's objective at scipy's parameters is scipy's.
    let cross = objective(&scipy_env, &pts);
    assert!(
        (cross - scipy_obj).abs() <= 1e-9 * scipy_obj,
        "distance implementations disagree: {cross} vs {scipy_obj}"
    );
}

#[test]
fn kappa_of_a_scaled_envelope_is_recovered() {
    let kappa = 1.14;
    for (label, sigma, inside) in [("noise-free", 0.0, 0.0), ("noisy", 0.3, 0.1)] {
        let pts = sample_points(
            &REFERENCE_ENVELOPE.scaled(kappa),
            &SynthOptions {
                n: 2000,
                noise_sigma: sigma,
                inside_fraction: inside,
                seed: 5,
                ..SynthOptions::default()
            },
        );
        let r = fit_kappa(&REFERENCE_ENVELOPE, &pts, &KappaOptions::default()).unwrap();
        println!(
            "kappa {label}: {:.6} (error {:+.2e}), objective {:.6} vs {:.6} at kappa = 1, {} evaluations",
            r.kappa,
            r.kappa / kappa - 1.0,
            r.objective,
            r.base_objective,
            r.evaluations
        );
        assert!(r.converged);
        assert!((r.kappa / kappa - 1.0).abs() < 5e-3);
    }
}

#[test]
fn evidence_tables_of_a_fit() {
    let pts = noisy_points(1200, 3);
    let r = fit(&pts, &FitOptions::default()).unwrap();
    let ev = fit_evidence(&r.envelope, &pts, &EvidenceOptions::default());
    let total: f64 = ev.classes.iter().map(|c| c.objective).sum();
    assert!((total - r.objective).abs() <= 1e-9 * r.objective);
    let dir = common::tmp("evidence");
    let files = ev.write_csv(&dir, "gl").unwrap();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(text.lines().count() > 1, "{}", f.display());
    }
    let samples = std::fs::read_to_string(dir.join("gl.limit_samples.csv")).unwrap();
    assert_eq!(samples.lines().count(), 1201);
}

#[test]
fn cli_fit_prints_the_envelope_json() {
    let dir = common::tmp("cli-fit");
    let csv = dir.join("gl.csv");
    write_gl_csv(&csv, &noisy_points(1000, 9)).unwrap();
    let out = Command::new(common::bin())
        .args(["fit", "--json"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = dir.join("e.json");
    std::fs::write(&json, &out.stdout).unwrap();
    let env = read_envelope_json(&json).unwrap();
    let e = errors("cli", &env, &REFERENCE_ENVELOPE);
    let ea = a_lat_max_error(&env, &REFERENCE_ENVELOPE);
    println!("cli: largest a_lat,max(v) error over 20..85 m/s {ea:.2e}");
    // 1,000 points, the default fit; reached (seed 9): r⁺ +0.84 %, r⁻ −0.07 %,
    // a_lat,max 1.38 % at worst over 20–85 m/s.
    assert!(e[3].abs() < 0.0125 && e[4].abs() < 0.002, "{e:?}");
    assert!(ea < 0.02, "a_lat,max error {ea}");
    let keys: Vec<String> =
        serde_json::from_slice::<serde_json::Map<String, serde_json::Value>>(&out.stdout)
            .unwrap()
            .keys()
            .cloned()
            .collect();
    assert_eq!(keys.len(), 5);

    let human = Command::new(common::bin())
        .arg("fit")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(human.status.success());
    let text = String::from_utf8_lossy(&human.stdout);
    println!("{text}");
    assert!(text.contains("Nelder–Mead") && text.contains("converged") && text.contains("r_pos"));
    // The reference envelope's downforce: the quadratic wins on held-out stretches.
    assert!(
        text.contains("speed quadratic a_lat,max, chosen by held-out loss"),
        "{text}"
    );

    // The combined floor is asked for by name and named in the report's bounds.
    assert!(!text.contains("combined floor"), "{text}");
    let combined = Command::new(common::bin())
        .args(["fit", "--fit-bounds", "combined"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(combined.status.success());
    let combined = String::from_utf8_lossy(&combined.stdout);
    assert!(
        combined.contains("each band's 95th-percentile normalised radius ≤ 1.111 (combined floor)"),
        "{combined}"
    );

    let constant = Command::new(common::bin())
        .args(["fit", "--json", "--fit-speed-model", "constant"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(constant.status.success());
    std::fs::write(&json, &constant.stdout).unwrap();
    let flat = read_envelope_json(&json).unwrap();
    assert!(flat.c1 == 0.0 && flat.c2 == 0.0, "{flat:?}");
    // A constant cannot follow 12.9 → 21.3 m/s² over 20–85 m/s.
    assert!(a_lat_max_error(&flat, &REFERENCE_ENVELOPE) > 0.2);
}

#[test]
fn cli_fit_bad_input_is_a_one_line_error_with_exit_code_2() {
    let dir = common::tmp("cli-fit-bad");
    let csv = dir.join("bad.csv");
    std::fs::write(&csv, "a_lat_mps2,a_p_mps2,v_mps\n1,2,30\n3,nan,40\n").unwrap();
    let out = Command::new(common::bin())
        .arg("fit")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("bad.csv") && err.contains("a_p_mps2") && err.contains("line 3"),
        "{err}"
    );

    std::fs::write(&csv, "a_lat,a_p_mps2,v_mps\n1,2,30\n").unwrap();
    let out = Command::new(common::bin())
        .arg("fit")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a_lat_mps2: column missing"));

    let missing = dir.join("nope.csv");
    let out = Command::new(common::bin())
        .arg("fit")
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// The acceptance case taken literally: grip-limited points of simulated laps (the lap
/// simulator's 100 Hz telemetry with sensor noise, through MCAP and ingest), plus 10 %
/// off-limit points strictly inside the envelope. c2 is weakly determined (v², v and 1
/// are nearly collinear over the speed range), so the laps of a whole session are pooled.
/// Reached (seed 21): c1 −0.19 %, c2 +2.7 %, c3 −0.20 %, r⁺ −0.22 %, r⁻ +0.09 %; the
/// bounds leave about half again as margin (the acceptance is r± 1.5 %).
#[test]
fn simulated_session_with_fast_transitions_recovers_the_envelope() {
    use lapmcap::ingest::ChannelMap;
    use lapmcap::lap::{LapTable, TableOptions};
    use lapmcap::sim::{self, SimOptions, SimTrack};
    use lapmcap::study::Session;
    use lapmcap::vehicle::Vehicle;

    let dir = common::tmp("sim_fit");
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let truth = sim::default_envelope();
    let opts = SimOptions {
        laps: 8,
        out_in_laps: false,
        grip_spread: 0.0,
        seed: 21,
        envelope: truth,
        ..SimOptions::default()
    };
    let vehicle = Vehicle::f1_hybrid();
    let session = sim::simulate(&track, &vehicle, &opts).unwrap();
    let path = dir.join("session.mcap");
    sim::write::write_mcap(
        &path,
        &session,
        sim::write::Layout::Canonical,
        1_700_000_000_000_000_000,
    )
    .unwrap();
    let s = Session::read(&path, &ChannelMap::canonical()).unwrap();
    let mut points = Vec::new();
    for info in s.laps.iter().filter(|l| l.complete) {
        let (_, samples) = s.lap(Some(info.number)).unwrap();
        let t = LapTable::build(&samples, &vehicle, &TableOptions::default(), &path).unwrap();
        points.extend(t.gl_samples);
    }
    // 10 % off-limit points: strictly inside the envelope at the speeds of the data.
    let mut rng = lapmcap::numeric::rng::Rng::new(99);
    let n_in = points.len() / 9;
    for i in 0..n_in {
        let p = points[(i * 7919) % points.len()];
        let a = truth.a_lat_max(p.v);
        let rho = 0.3 + 0.6 * rng.uniform();
        let th = std::f64::consts::PI * rng.uniform();
        // Upper or lower half, each with its own r.
        let a_p = if rng.uniform() < 0.5 {
            truth.r_pos
        } else {
            -truth.r_neg
        } * rho
            * a
            * th.sin();
        points.push(lapmcap::envelope::GlPoint {
            v: p.v,
            a_lat: rho * a * th.cos(),
            a_p,
        });
    }
    let report = fit(&points, &FitOptions::paper()).unwrap();
    print_report("simulated session", &report);
    let e = errors("simulated session", &report.envelope, &truth);
    let at_truth = objective(&truth, &points);
    println!(
        "{} points ({} off-limit): objective {:.3} vs {:.3} at the true parameters",
        points.len(),
        n_in,
        report.objective,
        at_truth
    );
    assert_within(
        "simulated session",
        &e,
        [0.003, 0.04, 0.003, 0.0035, 0.0015],
    );
    assert!(report.objective <= at_truth);
}

/// Needs `../shared`: run by `shared_data`. The F1 car at the limit on the Hungaroring's
/// racing line: the lap corners only below about 50 m/s and brakes from 80 m/s, so a
/// data-driven start breaks the non-decreasing bound and, moved to a flat start, once left
/// Nelder–Mead against the bounds with a flat a_lat,max (41.7 % off the truth) and r⁻
/// 44 % high. The second start (the fit without bounds) holds the truth (fidelity
/// benchmark, with the identified car: a_lat,max within 1.91 %, r⁺ +0.46 %, r⁻ +2.07 %).
pub fn budapest_f1_at_the_limit_fits_the_true_envelope(shared: &std::path::Path) {
    use lapmcap::lap::curvature::Polyline;
    use lapmcap::sim::{self, SimOptions, SimTrack};
    use lapmcap::study::{Input, NoProgress, Study, StudyOptions};
    use lapmcap::vehicle::Vehicle;
    let poly = Polyline::from_csv(&shared.join("data/tracks/racelines/Budapest.csv")).unwrap();
    let track = SimTrack::from_polyline("Budapest", &poly);
    let opts = SimOptions {
        laps: 3,
        seed: 21,
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &Vehicle::f1_hybrid(), &opts).unwrap();
    let dir = common::tmp("fit_budapest");
    let path = dir.join("budapest.mcap");
    sim::write::write_mcap(
        &path,
        &session,
        sim::write::Layout::Canonical,
        1_700_000_000_000_000_000,
    )
    .unwrap();
    let s = Study::run(
        &Input::open(&path).unwrap(),
        &StudyOptions {
            solve: false,
            ..StudyOptions::default()
        },
        &NoProgress,
    )
    .unwrap();
    let kappa = session
        .truth
        .laps
        .iter()
        .find(|l| l.number == s.lap.number)
        .unwrap()
        .kappa;
    let truth = opts.envelope.scaled(kappa);
    let f = s.envelope.fit.as_ref().unwrap();
    let e = s.envelope.envelope;
    let worst = (0..=100)
        .map(|k| f.v_min + (f.v_max - f.v_min) * k as f64 / 100.0)
        .map(|v| (e.a_lat_max(v) / truth.a_lat_max(v) - 1.0).abs())
        .fold(0.0, f64::max);
    let (rp, rn) = (e.r_pos / truth.r_pos - 1.0, e.r_neg / truth.r_neg - 1.0);
    println!(
        "Budapest F1: start {}, a_lat,max within {:.2} %, r+ {:+.2} %, r- {:+.2} %",
        f.start,
        100.0 * worst,
        100.0 * rp,
        100.0 * rn
    );
    assert!(f.converged, "{}", f.termination);
    assert!(worst < 0.025, "a_lat,max {worst}");
    // Reached here (the vehicle file's drag, no identification): 1.92 %, +1.02 %, +1.85 %.
    assert!(rp.abs() < 0.015 && rn.abs() < 0.025, "r+ {rp}, r- {rn}");
}
