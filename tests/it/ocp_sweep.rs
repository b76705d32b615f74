//! The tightness sweep of issue 15 on the shared circuits (needs `../shared`; long, so
//! `#[ignore]`d: run it with `cargo test --release --test ocp_sweep -- --ignored
//! --nocapture`): Silverstone and Spa × Δs 10/5/2/1 m × both cars × Problems 1 and 3,
//! and all shared racing lines at 5 and 2 m (both cars, Problem 1). Every solve must end
//! Ok with every relaxation tight by DESIGN.md's rule and no warning; the counts of
//! one-solve and fallback paths are printed. `LAPMCAP_SWEEP=pairs` or `=all` runs one
//! half only.

use crate::common;

use std::time::Instant;

use crate::ocp_util::*;
use lapmcap::lap::GridProfile;
use lapmcap::ocp::{solve, Problem, SolveOptions, PATH_ONE_SOLVE};
use lapmcap::vehicle::Vehicle;

#[derive(Default)]
struct Tally {
    solves: usize,
    one_solve: usize,
    fallback: usize,
    failed: Vec<String>,
    worst_513: f64,
    worst_loss: f64,
    worst_slack_j: f64,
}

impl Tally {
    fn run(&mut self, label: &str, prof: &GridProfile, veh: &Vehicle, problem: Problem) {
        let t = Instant::now();
        let r = solve(prof, veh, problem, &SolveOptions::default());
        let wall = t.elapsed().as_secs_f64();
        self.solves += 1;
        match r {
            Ok(s) => {
                let g513 = s.gaps.lethargy.max(s.gaps.kinetic_energy);
                let loss = s.gaps.max_loss();
                let slack = s.solver.relaxation_slack_j;
                let tight = g513 <= 1e-6 && (loss <= 1e-6 || slack <= 1e3) && s.warnings.is_empty();
                if s.solver.path == PATH_ONE_SOLVE {
                    self.one_solve += 1;
                } else {
                    self.fallback += 1;
                }
                println!(
                    "{label:34} T {:10.5} s  {:>34}  {:3} it  {wall:6.2} s  (5)/(13) {g513:.1e}  loss {loss:.1e}  slack {slack:8.1} J{}{}",
                    s.lap_time_s,
                    s.solver.path,
                    s.solver.iterations,
                    if s.second_stage_trigger.is_empty() { String::new() } else { format!("  trigger: {}", s.second_stage_trigger.join("; ")) },
                    if tight { "" } else { "  NOT TIGHT" }
                );
                self.worst_513 = self.worst_513.max(g513);
                self.worst_loss = self.worst_loss.max(loss);
                self.worst_slack_j = self.worst_slack_j.max(slack);
                if !tight {
                    self.failed.push(format!("{label}: not tight"));
                }
            }
            Err(e) => {
                println!("{label:34} FAILED after {wall:.2} s: {e}");
                self.failed.push(format!("{label}: {e}"));
            }
        }
    }
}

#[test]
#[ignore = "long sweep over the shared circuits; run with --ignored"]
fn tightness_sweep_over_the_shared_circuits() {
    let Some(shared) = common::shared("ocp_sweep") else {
        return;
    };
    let which = std::env::var("LAPMCAP_SWEEP").unwrap_or_default();
    let env = f1_envelope();
    let cars = [
        ("f1-hybrid", Vehicle::f1_hybrid()),
        ("simple-gt", Vehicle::simple_gt()),
    ];
    let mut pairs = Tally::default();
    if which != "all" {
        for track in ["Silverstone", "Spa"] {
            for ds in [10.0, 5.0, 2.0, 1.0] {
                let prof = raceline(&shared, track, ds);
                for (vname, veh) in &cars {
                    pairs.run(
                        &format!("{track} {ds} m {vname} p1"),
                        &prof,
                        veh,
                        Problem::P1(env),
                    );
                    let p3 = measured_p3(&prof, veh, &env);
                    pairs.run(&format!("{track} {ds} m {vname} p3"), &p3, veh, Problem::P3);
                }
            }
        }
    }
    let mut all = Tally::default();
    if which != "pairs" {
        let dir = shared.join("data/tracks/racelines");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .expect("racing lines")
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let p = e.path();
                if p.extension()? != "csv" {
                    return None;
                }
                Some(p.file_stem()?.to_string_lossy().into_owned())
            })
            .collect();
        names.sort();
        for name in &names {
            for ds in [5.0, 2.0] {
                let prof = raceline(&shared, name, ds);
                for (vname, veh) in &cars {
                    all.run(
                        &format!("{name} {ds} m {vname} p1"),
                        &prof,
                        veh,
                        Problem::P1(env),
                    );
                }
            }
        }
        println!("{} circuits", names.len());
    }
    for (name, t) in [
        ("Silverstone/Spa x 10/5/2/1 m x cars x P1/P3", &pairs),
        ("all circuits x 5/2 m x cars x P1", &all),
    ] {
        println!(
            "{name}: {} solves, {} in one solve, {} needed the fallback, {} failed; worst (5)/(13) {:.1e}, loss gap {:.1e}, slack {:.1} J",
            t.solves, t.one_solve, t.fallback, t.failed.len(), t.worst_513, t.worst_loss, t.worst_slack_j
        );
    }
    let failed: Vec<&String> = pairs.failed.iter().chain(&all.failed).collect();
    assert!(failed.is_empty(), "{failed:#?}");
}

/// The measurement behind [`lapmcap::ocp::WASTE_WEIGHT`]: for each ε (`LAPMCAP_EPS`,
/// default 1e-6,1e-5,1e-4) and Δs (`LAPMCAP_DS`, default 10,5,2,1) on Silverstone
/// (`LAPMCAP_TRACK`), both cars, Problem 1: the path, iterations, gaps, slack energy and
/// the lap-time shift against the plain minimum lap time (ε = 0, its first stage).
#[test]
#[ignore = "measurement; run with --ignored"]
fn waste_weight_probe() {
    let Some(shared) = common::shared("ocp_sweep_probe") else {
        return;
    };
    let list = |var: &str, def: &str| -> Vec<f64> {
        std::env::var(var)
            .unwrap_or_else(|_| def.into())
            .split(',')
            .map(|x| x.trim().parse().expect("number"))
            .collect()
    };
    let track = std::env::var("LAPMCAP_TRACK").unwrap_or_else(|_| "Silverstone".into());
    let env = f1_envelope();
    for ds in list("LAPMCAP_DS", "10,5,2,1") {
        let prof = raceline(&shared, &track, ds);
        for (vname, veh) in [
            ("f1-hybrid", Vehicle::f1_hybrid()),
            ("simple-gt", Vehicle::simple_gt()),
        ] {
            let plain = SolveOptions {
                waste_weight: 0.0,
                ..SolveOptions::default()
            };
            let p = solve(&prof, &veh, Problem::P1(env), &plain).expect("plain");
            let t0 = p.stages[0].lap_time_s;
            println!(
                "{track} {ds} m {vname} eps 0: T* {t0:.7} s, {} it, path {}, stage-1 loss gap {:.1e}, slack {:.1} J",
                p.stages[0].iterations,
                p.solver.path,
                p.stages[0].gaps.max_loss(),
                p.stages[0].relaxation_slack_j
            );
            for eps in list("LAPMCAP_EPS", "1e-6,1e-5,1e-4") {
                let opts = SolveOptions {
                    waste_weight: eps,
                    ..SolveOptions::default()
                };
                let t = Instant::now();
                match solve(&prof, &veh, Problem::P1(env), &opts) {
                    Ok(s) => println!(
                        "{track} {ds} m {vname} eps {eps:.0e}: dT/T* {:+.1e}, {} it, {:.2} s, path {}, stage-1 status {}, (5)/(13) {:.1e}, loss gap {:.1e}, slack {:.1} J, W {:.4} MJ, attempts {:?}",
                        (s.stages[0].lap_time_s - t0) / t0,
                        s.solver.iterations,
                        t.elapsed().as_secs_f64(),
                        s.solver.path,
                        s.stages[0].status,
                        s.stages[0].gaps.lethargy.max(s.stages[0].gaps.kinetic_energy),
                        s.stages[0].gaps.max_loss(),
                        s.stages[0].relaxation_slack_j,
                        s.stages[0].wasted_energy_j / 1e6,
                        s.stages[0].attempts,
                    ),
                    Err(e) => println!("{track} {ds} m {vname} eps {eps:.0e}: FAILED {e}"),
                }
            }
        }
    }
}
