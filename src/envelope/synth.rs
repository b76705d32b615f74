//! Deterministic synthetic g-g samples on (or inside) a known envelope, for tests,
//! benchmarks and demonstrations of the fit, drawn with the seeded generator of
//! [`crate::numeric::rng`]: speeds uniform over a range, angles uniform around
//! the ellipse, optional Gaussian sensor noise on both axes and a fraction of off-limit
//! points strictly inside the envelope (the paper's "fast transitions").

use serde::{Deserialize, Serialize};

use super::{Envelope, GlPoint};
use crate::numeric::rng::Rng;

/// The envelope the tests and benchmarks sample from: a GT-like car, a_lat,max ≈ 12.9 m/s²
/// at 20 m/s and ≈ 21.3 m/s² at 80 m/s.
pub const REFERENCE_ENVELOPE: Envelope = Envelope {
    c1: 1.2e-3,
    c2: 0.02,
    c3: 12.0,
    r_pos: 0.55,
    r_neg: 1.05,
    rho: 1.0,
};

/// What [`sample_points`] draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthOptions {
    /// Number of points.
    pub n: usize,
    /// Speed range [m/s], uniform.
    pub v_min: f64,
    pub v_max: f64,
    /// Standard deviation of the Gaussian noise added to a_lat and a_p [m/s²].
    pub noise_sigma: f64,
    /// Fraction of points drawn strictly inside the envelope.
    pub inside_fraction: f64,
    /// Normalised radius range of those inside points (0 < lo ≤ hi < 1).
    pub inside_radius: (f64, f64),
    /// Seed of the generator.
    pub seed: u64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            n: 2000,
            v_min: 20.0,
            v_max: 85.0,
            noise_sigma: 0.0,
            inside_fraction: 0.0,
            inside_radius: (0.3, 0.9),
            seed: 1,
        }
    }
}

/// Points at uniform speeds and angles on the envelope's halves (r⁺ above, r⁻ below;
/// half-ellipses, or the box ∩ ellipse of a combined radius), `inside_fraction` of them pulled strictly inside, then noise added.
pub fn sample_points(env: &Envelope, opts: &SynthOptions) -> Vec<GlPoint> {
    let mut rng = Rng::new(opts.seed);
    let n_inside = (opts.n as f64 * opts.inside_fraction).round() as usize;
    (0..opts.n)
        .map(|i| {
            let v = opts.v_min + (opts.v_max - opts.v_min) * rng.uniform();
            let t = std::f64::consts::TAU * rng.uniform();
            let a = env.a_lat_max(v);
            let r = if t.sin() >= 0.0 { env.r_pos } else { env.r_neg };
            // Spread the inside points over the sample instead of bunching them at the end.
            let inside = n_inside > 0 && (i * n_inside) % opts.n < n_inside;
            let rho = if inside {
                let (lo, hi) = opts.inside_radius;
                lo + (hi - lo) * rng.uniform()
            } else {
                1.0
            };
            // On the shape's boundary in the direction t (the gauge is 1 on the paper's).
            let g = if env.is_paper_shape() {
                1.0
            } else {
                env.gauge(t.cos(), t.sin())
            };
            let mut a_lat = rho * a * t.cos() / g;
            let mut a_p = rho * r * a * t.sin() / g;
            if opts.noise_sigma > 0.0 {
                a_lat += opts.noise_sigma * rng.normal();
                a_p += opts.noise_sigma * rng.normal();
            }
            GlPoint { a_lat, a_p, v }
        })
        .collect()
}

/// `points` with every `every`-th point that lies between 30° and 60° around `env`'s
/// half-ellipses (in the plane normalised by a_lat,max and r±·a_lat,max) moved `factor`
/// farther out: a car whose combined limit is larger than the half-ellipses through its
/// pure limits, each axis alone still at `env`.
pub fn pushed_out_combined(
    env: &Envelope,
    points: &[GlPoint],
    every: usize,
    factor: f64,
) -> Vec<GlPoint> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let a = env.a_lat_max(p.v);
            let r = if p.a_p >= 0.0 { env.r_pos } else { env.r_neg };
            let angle = (p.a_p / (r * a))
                .abs()
                .atan2(p.a_lat.abs() / a)
                .to_degrees();
            let f = if (30.0..60.0).contains(&angle) && i % every.max(1) == 0 {
                factor
            } else {
                1.0
            };
            GlPoint {
                a_lat: f * p.a_lat,
                a_p: f * p.a_p,
                v: p.v,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_fraction_is_respected() {
        let env = Envelope {
            c1: 1e-3,
            c2: 0.0,
            c3: 10.0,
            r_pos: 0.5,
            r_neg: 1.0,
            rho: 1.0,
        };
        let opts = SynthOptions {
            n: 1000,
            inside_fraction: 0.1,
            ..SynthOptions::default()
        };
        let pts = sample_points(&env, &opts);
        let inside = pts
            .iter()
            .filter(|p| crate::envelope::fit::normalised_radius(&env, p) < 0.95)
            .count();
        assert_eq!(inside, 100);
    }
}
