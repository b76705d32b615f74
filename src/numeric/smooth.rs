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

/// Leave-one-out cross-validation score of [`periodic`] with σ = `sigma` on samples y(s)
/// (NaN = unusable): the mean squared difference between each sample and the kernel
/// estimate at its position from the other samples — those fewer than `block` usable
/// samples away left out too (h-block cross-validation: with noise correlated over a few
/// samples, the neighbours would predict it and the score would favour no smoothing) —
/// over every `stride`-th usable sample
/// whose whole window lies inside (0, `period`) (no wrap needed). None when no sample
/// has a neighbour within its window. Noise-dominated samples favour a wide kernel,
/// sharp features a narrow one: the σ of the least score balances the two.
pub fn loo_score(
    s: &[f64],
    y: &[f64],
    period: f64,
    sigma: f64,
    stride: usize,
    block: usize,
) -> Option<f64> {
    let h = 5.0 * sigma;
    let inv = 0.5 / (sigma * sigma);
    let floor = (-12.5f64).exp();
    let xs: Vec<(f64, f64)> = s
        .iter()
        .zip(y)
        .filter(|(_, y)| !y.is_nan())
        .map(|(a, b)| (*a, *b))
        .collect();
    let (mut sum, mut n) = (0.0, 0usize);
    for i in (0..xs.len()).step_by(stride.max(1)) {
        let (q, yq) = xs[i];
        if q < h || q > period - h {
            continue;
        }
        let lo = xs.partition_point(|p| p.0 < q - h);
        let (mut sw, mut swy) = (0.0, 0.0);
        for (j, &(si, yi)) in xs[lo..]
            .iter()
            .enumerate()
            .take_while(|(_, p)| p.0 <= q + h)
        {
            if (lo + j).abs_diff(i) < block.max(1) {
                continue;
            }
            let d = si - q;
            let w = ((-d * d * inv).exp() - floor).max(0.0);
            sw += w;
            swy += w * yi;
        }
        if sw > 1e-9 {
            let r = yq - swy / sw;
            sum += r * r;
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// The lag (in samples, from 1) at which the first differences of the usable samples of
/// y stop being positively correlated: 1 for white noise on a densely sampled signal
/// (its differences anti-correlate), more where the samples were filtered or
/// interpolated from a slower source. Capped at `max_lag`.
pub fn decorrelation_lag(y: &[f64], max_lag: usize) -> usize {
    let v: Vec<f64> = y.iter().copied().filter(|x| !x.is_nan()).collect();
    let d: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
    if d.len() < 2 * max_lag.max(1) + 10 {
        return 1;
    }
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>();
    if var <= 0.0 {
        return 1;
    }
    for lag in 1..=max_lag {
        let c: f64 = d
            .iter()
            .zip(&d[lag..])
            .map(|(a, b)| (a - mean) * (b - mean))
            .sum();
        if c / var <= 0.0 {
            return lag;
        }
    }
    max_lag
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
    fn the_loo_score_is_least_near_the_kernel_that_balances_noise_and_detail() {
        // A sine of 60 m wavelength sampled every 0.5 m with noise of 0.3 (its amplitude
        // 1): a kernel much narrower than the wavelength keeps the noise, a wide one
        // flattens the sine. The least score lies in between and is above the noise's
        // variance, 0.09, only by a little.
        let n = 4000;
        let period = 0.5 * n as f64;
        let mut rng = crate::numeric::rng::Rng::new(7);
        let s: Vec<f64> = (0..n).map(|i| 0.5 * i as f64).collect();
        let y: Vec<f64> = s
            .iter()
            .map(|s| (std::f64::consts::TAU * s / 60.0).sin() + 0.3 * rng.normal())
            .collect();
        let sigmas = [0.5, 1.0, 2.0, 3.0, 4.0, 8.0, 16.0];
        let score: Vec<f64> = sigmas
            .iter()
            .map(|h| loo_score(&s, &y, period, *h, 1, 1).unwrap())
            .collect();
        let best = (0..sigmas.len())
            .min_by(|a, b| score[*a].total_cmp(&score[*b]))
            .unwrap();
        assert!((2.0..=4.0).contains(&sigmas[best]), "{sigmas:?} {score:?}");
        assert!(score[best] > 0.09 && score[best] < 0.1, "{score:?}");
        assert!(
            score[0] > score[best] && score[6] > 2.0 * score[best],
            "{score:?}"
        );
        // Without noise the narrowest kernel wins.
        let clean: Vec<f64> = s
            .iter()
            .map(|s| (std::f64::consts::TAU * s / 60.0).sin())
            .collect();
        let a = loo_score(&s, &clean, period, 1.0, 1, 1).unwrap();
        let b = loo_score(&s, &clean, period, 4.0, 1, 1).unwrap();
        assert!(a < b, "{a} {b}");
        assert_eq!(loo_score(&s[..1], &y[..1], period, 1.0, 1, 1), None);
    }

    #[test]
    fn a_blocked_score_sees_through_noise_interpolated_from_a_slower_source() {
        // The same sine and noise, but the noise drawn every 10th sample and linearly
        // interpolated between (a 10 Hz channel on 100 Hz rows): plain leave-one-out
        // lets the neighbours predict the noise and picks the narrowest kernel; the
        // differences decorrelate after about 10 samples, the values after 20, and
        // leaving those out finds the wide kernel the noise needs.
        let n = 8000;
        let period = 0.5 * n as f64;
        let mut rng = crate::numeric::rng::Rng::new(3);
        let knots: Vec<f64> = (0..=n / 10).map(|_| 0.3 * rng.normal()).collect();
        let s: Vec<f64> = (0..n).map(|i| 0.5 * i as f64).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let (k, f) = (i / 10, (i % 10) as f64 / 10.0);
                let e = knots[k] * (1.0 - f) + knots[k + 1] * f;
                (std::f64::consts::TAU * s[i] / 200.0).sin() + e
            })
            .collect();
        let white: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        assert_eq!(decorrelation_lag(&white, 50), 1);
        let lag = decorrelation_lag(&y, 50);
        assert!((8..=12).contains(&lag), "{lag}");
        let sigmas = [1.0, 2.0, 4.0, 8.0, 16.0];
        let best = |block: usize| {
            // A kernel with no sample beyond the block has no score.
            let sc: Vec<(f64, f64)> = sigmas
                .iter()
                .filter_map(|h| loo_score(&s, &y, period, *h, 1, block).map(|c| (*h, c)))
                .collect();
            sc.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap().0
        };
        assert_eq!(best(1), 1.0);
        // The values stay correlated for twice the differences' lag.
        assert!(best(2 * lag - 1) >= 8.0, "{}", best(2 * lag - 1));
    }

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
