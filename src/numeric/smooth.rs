//! Periodic Gaussian smoothing over distance: the kernel the curvature reconstruction
//! and the x/y path use on a closed lap (samples near the line see across it); and a
//! plain Gaussian of a uniformly sampled series (the IMU axis check's common filter).

/// Periodic Gaussian-kernel smoothing (σ = `sigma`, cut at ±5σ and shifted to reach zero
/// there) of samples y(s) (NaN = unusable) onto `at`. Weights that vanish continuously
/// leave no jumps as samples enter the window, so the result can be differentiated twice
/// (a box, or a Gaussian cut off abruptly, puts kinks into the curvature). Positions with
/// no usable sample within 5σ are filled by periodic linear interpolation.
pub fn periodic(s: &[f64], y: &[f64], period: f64, at: &[f64], sigma: f64) -> Vec<f64> {
    let h = 5.0 * sigma;
    let inv = 0.5 / (sigma * sigma);
    let floor = (-12.5f64).exp();
    // Extend by the wrapped neighbours so windows near the ends see across the line.
    let mut xs: Vec<(f64, f64)> = Vec::with_capacity(s.len() + 64);
    for (&si, &yi) in s.iter().zip(y) {
        if yi.is_nan() {
            continue;
        }
        if si >= period - h {
            xs.push((si - period, yi));
        }
    }
    let base = xs.len();
    xs.extend(
        s.iter()
            .zip(y)
            .filter(|(_, y)| !y.is_nan())
            .map(|(a, b)| (*a, *b)),
    );
    let core_end = xs.len();
    for i in base..core_end {
        let (si, yi) = xs[i];
        if si <= h {
            xs.push((si + period, yi));
        }
    }
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<f64> = at
        .iter()
        .map(|&q| {
            let lo = xs.partition_point(|p| p.0 < q - h);
            let (mut sw, mut swy) = (0.0, 0.0);
            for &(si, yi) in xs[lo..].iter().take_while(|p| p.0 <= q + h) {
                let d = si - q;
                let w = ((-d * d * inv).exp() - floor).max(0.0);
                sw += w;
                swy += w * yi;
            }
            if sw > 0.0 {
                swy / sw
            } else {
                f64::NAN
            }
        })
        .collect();
    fill_gaps(at, &mut out, period);
    out
}

fn fill_gaps(x: &[f64], y: &mut [f64], period: f64) {
    let good: Vec<usize> = (0..y.len()).filter(|&i| !y[i].is_nan()).collect();
    if good.is_empty() || good.len() == y.len() {
        return;
    }
    let gx: Vec<f64> = good.iter().map(|&i| x[i]).collect();
    let gy: Vec<f64> = good.iter().map(|&i| y[i]).collect();
    // interp_periodic expects positions from 0: shift by the first good one.
    let x0 = gx[0];
    let rel: Vec<f64> = gx.iter().map(|v| v - x0).collect();
    for i in 0..y.len() {
        if y[i].is_nan() {
            y[i] = super::interp::periodic(&rel, &gy, period, x[i] - x0);
        }
    }
}

/// Gaussian smoothing of a uniformly sampled series (σ = `sigma` samples, cut at ±3σ),
/// NaN samples left out and the weights renormalised (at the ends too); NaN where no
/// finite sample is within reach.
pub fn gaussian_uniform(y: &[f64], sigma: f64) -> Vec<f64> {
    let half = (3.0 * sigma).ceil() as isize;
    let w: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let n = y.len() as isize;
    (0..n)
        .map(|i| {
            let (mut s, mut ws) = (0.0, 0.0);
            for (j, wk) in (-half..=half).zip(&w) {
                let k = i + j;
                if k >= 0 && k < n && y[k as usize].is_finite() {
                    s += wk * y[k as usize];
                    ws += wk;
                }
            }
            if ws > 0.0 {
                s / ws
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_preserves_constants_and_fills_gaps() {
        let s: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let mut y = vec![2.0; 100];
        for v in y.iter_mut().take(60).skip(40) {
            *v = f64::NAN;
        }
        let at: Vec<f64> = (0..20).map(|i| i as f64 * 5.0).collect();
        let out = periodic(&s, &y, 100.0, &at, 1.0);
        assert!(out.iter().all(|v| (v - 2.0).abs() < 1e-12), "{out:?}");
    }
}
