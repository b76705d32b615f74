//! Benchmark of the envelope fit (Problem 2): times a whole `envelope::fit` of 5,000
//! synthetic grip-limited points (sensor noise σ = 0.3 m/s², 10 % off-limit points inside)
//! with std::time::Instant over a few repetitions and prints the median.
//! Run: `cargo bench --bench fit` (optionally `-- N_POINTS REPS`).

use std::time::Instant;

use lapmcap::envelope::synth::{sample_points, SynthOptions, REFERENCE_ENVELOPE};
use lapmcap::envelope::{fit, gg_distance, FitOptions};

fn main() {
    // `cargo bench` passes `--bench`; take the first numeric arguments.
    let nums: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n = nums.first().copied().unwrap_or(5000);
    let reps = nums.get(1).copied().unwrap_or(7).max(1);
    let truth = REFERENCE_ENVELOPE;
    let opts = SynthOptions {
        n,
        noise_sigma: 0.3,
        inside_fraction: 0.1,
        seed: 2024,
        ..SynthOptions::default()
    };
    let pts = sample_points(&truth, &opts);

    // Cost of one objective evaluation (n exact distances).
    let t = Instant::now();
    let evals = 200;
    let mut acc = 0.0;
    for _ in 0..evals {
        acc += pts
            .iter()
            .map(|p| gg_distance(&truth, p.a_lat, p.a_p, p.v))
            .sum::<f64>();
    }
    let per_eval = t.elapsed().as_secs_f64() / evals as f64;
    println!(
        "objective evaluation ({n} points): {:.1} µs ({:.1} ns per distance) [{acc:.3e}]",
        per_eval * 1e6,
        per_eval * 1e9 / n as f64
    );

    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let t = Instant::now();
        let r = fit(&pts, &FitOptions::default()).expect("fit");
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    if let Some(r) = last {
        let e = r.envelope;
        println!(
            "fit of {n} points: median {:.1} ms over {reps} runs (min {:.1} ms, max {:.1} ms)",
            median * 1e3,
            times[0] * 1e3,
            times[times.len() - 1] * 1e3
        );
        println!(
            "  {} NM runs, {} iterations, {} evaluations, objective {:.6} (truth {:.6}), converged {}",
            r.starts.len(),
            r.iterations,
            r.evaluations,
            r.objective,
            lapmcap::envelope::objective(&truth, &pts),
            r.converged
        );
        println!(
            "  c1 {:+.3} %  c2 {:+.3} %  c3 {:+.3} %  r+ {:+.3} %  r- {:+.3} %",
            100.0 * (e.c1 / truth.c1 - 1.0),
            100.0 * (e.c2 / truth.c2 - 1.0),
            100.0 * (e.c3 / truth.c3 - 1.0),
            100.0 * (e.r_pos / truth.r_pos - 1.0),
            100.0 * (e.r_neg / truth.r_neg - 1.0)
        );
        for s in &r.starts {
            println!(
                "    run: {} it, {} ev, obj {:.9}, {}",
                s.iterations, s.evaluations, s.objective, s.termination
            );
        }
    }
}
