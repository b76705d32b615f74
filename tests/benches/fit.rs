//! Benchmarks (divan) of the envelope fit (Problem 2) on synthetic grip-limited points
//! (sensor noise σ = 0.3 m/s², 10 % off-limit points inside the envelope): one objective
//! evaluation (n exact g-g distances) and a whole `envelope::fit`, by default (the speed
//! model and the shape chosen by held-out loss), with the half-ellipses given (the
//! reference the shape choice's cost is read against) and with the quadratic and the
//! half-ellipses given (the reference of both choices), in the same run.
//! Run: `cargo bench --bench fit`.

use divan::counter::ItemsCount;
use divan::Bencher;

use lapmcap::envelope::synth::{sample_points, SynthOptions, REFERENCE_ENVELOPE};
use lapmcap::envelope::{fit, objective, FitOptions, GlPoint, ShapeKind, SpeedKind};

fn main() {
    divan::main();
}

fn points(n: usize) -> Vec<GlPoint> {
    sample_points(
        &REFERENCE_ENVELOPE,
        &SynthOptions {
            n,
            noise_sigma: 0.3,
            inside_fraction: 0.1,
            seed: 2024,
            ..SynthOptions::default()
        },
    )
}

/// Σ δ_i over n points at the true envelope.
#[divan::bench(args = [5000])]
fn objective_evaluation(bencher: Bencher, n: usize) {
    let pts = points(n);
    bencher
        .counter(ItemsCount::new(n))
        .bench(|| objective(&REFERENCE_ENVELOPE, divan::black_box(&pts)));
}

/// The whole Problem 2 fit (Nelder–Mead with restarts).
#[divan::bench(args = [1000, 5000], sample_count = 7, sample_size = 1)]
fn whole_fit(bencher: Bencher, n: usize) {
    let pts = points(n);
    bencher.bench(|| fit(divan::black_box(&pts), &FitOptions::default()).expect("fit"));
}

/// The whole fit with the half-ellipses given: the speed model's choice, not the shape's.
#[divan::bench(args = [1000, 5000], sample_count = 7, sample_size = 1)]
fn whole_fit_given_half_ellipses(bencher: Bencher, n: usize) {
    let pts = points(n);
    let opts = FitOptions {
        shape: ShapeKind::HalfEllipses,
        ..FitOptions::default()
    };
    bencher.bench(|| fit(divan::black_box(&pts), &opts).expect("fit"));
}

/// The whole fit with the quadratic and the half-ellipses given: no held-out choice.
#[divan::bench(args = [1000, 5000], sample_count = 7, sample_size = 1)]
fn whole_fit_given_quadratic(bencher: Bencher, n: usize) {
    let pts = points(n);
    let opts = FitOptions {
        speed_model: Some(SpeedKind::Quadratic),
        shape: ShapeKind::HalfEllipses,
        ..FitOptions::default()
    };
    bencher.bench(|| fit(divan::black_box(&pts), &opts).expect("fit"));
}
