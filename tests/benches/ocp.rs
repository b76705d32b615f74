//! Benchmark of the Problem 1 / 3 SOCP (issues 4 and 15): builds the grid profile of a
//! racing line at each Δs, runs the whole solve (every stage and attempt, the default
//! options unless a lever is switched off) a few times and prints one JSON line per Δs
//! with the whole solve's wall time beside stage 1's build and solve time, iterations,
//! the path taken, sizes and lap time. With
//! `--write-csv DIR` it also writes each grid profile as a curvature CSV so that
//! `scripts/bench` can time the cvxpy reference on exactly the same grid (plus the
//! envelope used, as `envelope.json`).
//!
//! Usage: cargo bench --bench ocp -- [--track PATH] [--ds 10,5,2,1] [--problem p1|p3]
//!        [--vehicle f1-hybrid|simple-gt|PATH] [--repeat 3] [--write-csv DIR]
//!        [--waste-weight EPS] [--no-fast] [--no-fallback]  (levers, side by side)

use std::path::{Path, PathBuf};
use std::time::Instant;

use lapmcap::envelope::Envelope;
use lapmcap::lap::GridProfile;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;

fn main() {
    if let Err(e) = run() {
        eprintln!("bench: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let shared = std::env::var_os("LAPMCAP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("shared")
        });
    let mut track = shared.join("data/tracks/racelines/Silverstone.csv");
    let mut dss = vec![10.0, 5.0, 2.0, 1.0];
    let mut problem = "p1".to_string();
    let mut vehicle = "f1-hybrid".to_string();
    let mut repeat = 3usize;
    let mut csv_dir: Option<PathBuf> = None;
    let mut opts = SolveOptions::default();
    let mut env = Envelope {
        c1: 5e-3,
        c2: 0.02,
        c3: 18.0,
        r_pos: 0.55,
        r_neg: 1.05,
        rho: 1.0,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--track" => track = PathBuf::from(val()?),
            "--ds" => {
                dss = val()?
                    .split(',')
                    .map(|s| s.parse::<f64>().map_err(|e| format!("--ds: {e}")))
                    .collect::<Result<_, _>>()?
            }
            "--problem" => problem = val()?,
            "--vehicle" => vehicle = val()?,
            "--repeat" => repeat = val()?.parse().map_err(|e| format!("--repeat: {e}"))?,
            "--write-csv" => csv_dir = Some(PathBuf::from(val()?)),
            "--envelope" => {
                let v: Vec<f64> = val()?
                    .split(',')
                    .map(|s| s.parse::<f64>().map_err(|e| format!("--envelope: {e}")))
                    .collect::<Result<_, _>>()?;
                if v.len() != 5 {
                    return Err("--envelope needs c1,c2,c3,r_pos,r_neg".into());
                }
                env = Envelope {
                    c1: v[0],
                    c2: v[1],
                    c3: v[2],
                    r_pos: v[3],
                    r_neg: v[4],
                    rho: 1.0,
                };
            }
            "--waste-weight" => {
                opts.waste_weight = val()?.parse().map_err(|e| format!("--waste-weight: {e}"))?
            }
            "--no-fast" => opts.fast_first = false,
            "--no-fallback" => opts.lexicographic = false,
            "--bench" => {}
            other => return Err(format!("unknown argument {other}")),
        }
    }
    let veh = match vehicle.as_str() {
        "f1-hybrid" => Vehicle::f1_hybrid(),
        "simple-gt" => Vehicle::simple_gt(),
        p => Vehicle::from_file(Path::new(p)).map_err(|e| e.to_string())?,
    };
    if let Some(d) = &csv_dir {
        let json = serde_json::to_string(&env).map_err(|e| e.to_string())?;
        std::fs::write(d.join("envelope.json"), json).map_err(|e| e.to_string())?;
    }
    for ds in dss {
        let prof = GridProfile::from_raceline(&track, ds, 10.0).map_err(|e| e.to_string())?;
        if let Some(d) = &csv_dir {
            prof.write_csv(&d.join(format!("ds{ds}.csv")))
                .map_err(|e| e.to_string())?;
        }
        let prob = if problem == "p3" {
            Problem::P3
        } else {
            Problem::P1(env)
        };
        let mut best: Option<(f64, f64, f64, lapmcap::ocp::Solution)> = None;
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            let s = solve(&prof, &veh, prob, &opts).map_err(|e| e.to_string())?;
            let wall = t.elapsed().as_secs_f64();
            let (b, sv) = (s.stages[0].build_time_s, s.stages[0].solve_time_s);
            if best.as_ref().is_none_or(|x| wall < x.0) {
                best = Some((wall, b, sv, s));
            }
        }
        let Some((wall, b, sv, s)) = best else {
            continue;
        };
        let line = serde_json::json!({
            "ds": ds,
            "n": s.n_nodes,
            "n_var": s.n_variables,
            "n_con": s.n_constraints,
            "build_s": b,
            "solve_s": sv,
            "total_s": wall,
            "iterations": s.stages[0].iterations,
            "iterations_total": s.solver.iterations,
            "stages": s.stages.len(),
            "path": s.solver.path,
            "attempts": s.stages.iter().map(|st| st.attempts.len()).sum::<usize>(),
            "status": s.solver.status,
            "lap_time_s": s.lap_time_s,
            "max_gap": s.solver.max_relaxation_gap,
            "slack_j": s.solver.relaxation_slack_j,
            "kkt_dim": s.stages[0].kkt_dim,
            "kkt_nnz": s.stages[0].kkt_nnz,
            "ldl_nnz": s.stages[0].ldl_nnz,
        });
        println!("{line}");
    }
    Ok(())
}
