//! Linear interpolation, one implementation for every abscissa lapmcap interpolates on:
//! distance along a lap (`f64`, metres), log time (`u64`, nanoseconds, kept integer so
//! 1.7e18-ns timestamps lose no precision), and a closed lap (periodic in its length).
//! Edge values are held outside the data's span; the previous-value lookup serves
//! discrete signals (a lap counter).

/// An abscissa: how far `q` lies between `a` and `b`, and the interpolated value there.
pub trait Abscissa: Copy + PartialOrd {
    /// y0 + (y1 − y0)·(q − a)/(b − a), evaluated in the type's own arithmetic.
    fn lerp(q: Self, a: Self, b: Self, y0: f64, y1: f64) -> f64;
}

impl Abscissa for f64 {
    fn lerp(q: f64, a: f64, b: f64, y0: f64, y1: f64) -> f64 {
        y0 + (y1 - y0) * (q - a) / (b - a)
    }
}

impl Abscissa for u64 {
    fn lerp(q: u64, a: u64, b: u64, y0: f64, y1: f64) -> f64 {
        y0 + (y1 - y0) * ((q - a) as f64 / (b - a) as f64)
    }
}

/// The interpolation loop over sorted query points: `n` samples read through `x`/`y`.
/// Samples with equal abscissae take the value of the first of them.
fn linear_by<X: Abscissa>(
    n: usize,
    x: impl Fn(usize) -> X,
    y: impl Fn(usize) -> f64,
    at: &[X],
) -> Vec<f64> {
    let mut out = Vec::with_capacity(at.len());
    if n == 0 {
        return out;
    }
    let mut j = 0;
    for &q in at {
        while j + 1 < n && x(j + 1) <= q {
            j += 1;
        }
        let v = if q <= x(0) {
            y(0)
        } else if j + 1 >= n {
            y(n - 1)
        } else if x(j + 1) > x(j) {
            X::lerp(q, x(j), x(j + 1), y(j), y(j + 1))
        } else {
            y(j)
        };
        out.push(v);
    }
    out
}

/// Linear interpolation of y(x) (x non-decreasing) at sorted positions `at`.
pub fn linear(x: &[f64], y: &[f64], at: &[f64]) -> Vec<f64> {
    linear_by(x.len().min(y.len()), |i| x[i], |i| y[i], at)
}

/// Linear interpolation of a time series (sorted, distinct times) at sorted times `at`.
pub fn linear_series(s: &[(u64, f64)], at: &[u64]) -> Vec<f64> {
    linear_by(s.len(), |i| s[i].0, |i| s[i].1, at)
}

/// The last value at or before each of the sorted times `at` (the first value before the
/// series starts).
pub fn previous_series(s: &[(u64, f64)], at: &[u64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(at.len());
    if s.is_empty() {
        return out;
    }
    let mut j = 0;
    for &t in at {
        while j + 1 < s.len() && s[j + 1].0 <= t {
            j += 1;
        }
        out.push(s[j].1);
    }
    out
}

/// Linear interpolation of a periodic profile (period `period`, sample positions `x`
/// increasing from x[0] = 0 and below `period`) at `q`. An infinite neighbour makes the
/// result infinite (bounded and unbounded stretches of a v_max profile are not blended).
pub fn periodic(x: &[f64], y: &[f64], period: f64, q: f64) -> f64 {
    let n = x.len();
    if n == 1 {
        return y[0];
    }
    let q = q.rem_euclid(period);
    // index of the last sample at or below q
    let i = match x.partition_point(|&xi| xi <= q) {
        0 => return lerp_finite(x[n - 1] - period, y[n - 1], x[0], y[0], q),
        i => i - 1,
    };
    if i + 1 < n {
        lerp_finite(x[i], y[i], x[i + 1], y[i + 1], q)
    } else {
        lerp_finite(x[n - 1], y[n - 1], x[0] + period, y[0], q)
    }
}

fn lerp_finite(x0: f64, y0: f64, x1: f64, y1: f64, q: f64) -> f64 {
    if x1 <= x0 {
        return y0;
    }
    if y0.is_infinite() || y1.is_infinite() {
        return f64::INFINITY;
    }
    f64::lerp(q, x0, x1, y0, y1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_edges_and_interpolates_inside() {
        let x = [0.0, 1.0, 1.0, 3.0];
        let y = [0.0, 2.0, 5.0, 9.0];
        assert_eq!(linear(&x, &y, &[-1.0, 0.5, 2.0, 4.0]), [0.0, 1.0, 7.0, 9.0]);
    }

    #[test]
    fn time_series_on_a_fast_base() {
        let slow = [(0, 0.0), (20, 4.0), (40, 8.0)];
        let at = [0, 10, 20, 30, 40, 50];
        assert_eq!(linear_series(&slow, &at), [0.0, 2.0, 4.0, 6.0, 8.0, 8.0]);
        assert_eq!(previous_series(&slow, &at), [0.0, 0.0, 4.0, 4.0, 8.0, 8.0]);
    }

    #[test]
    fn periodic_interpolation_wraps() {
        let x = [0.0, 1.0, 2.0];
        let y = [0.0, 1.0, 2.0];
        // period 3: between x=2 (y=2) and x=3 (= x0, y=0)
        assert!((periodic(&x, &y, 3.0, 2.5) - 1.0).abs() < 1e-12);
        assert!((periodic(&x, &y, 3.0, 3.5) - 0.5).abs() < 1e-12);
        assert!((periodic(&x, &y, 3.0, -0.5) - 1.0).abs() < 1e-12);
        assert!(periodic(&x, &[0.0, f64::INFINITY, 2.0], 3.0, 0.5).is_infinite());
    }
}
