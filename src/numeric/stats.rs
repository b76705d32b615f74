//! Small statistics of measured samples: quantiles (NaN-free, nearest rank on the
//! sorted values), the local least-squares slope of a time series, linear or from a
//! local quadratic (a derivative that averages out sample noise), and dense linear least squares with optional weights
//! (normal equations, Gaussian elimination with partial pivoting) for the few-parameter
//! models of the pipeline.

/// The `q`-quantile (0 ≤ q ≤ 1) of the finite values, by linear interpolation between
/// the order statistics; `None` when there is none.
pub fn quantile(values: impl IntoIterator<Item = f64>, q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(quantile_sorted(&v, q))
}

/// The `q`-quantile of values sorted ascending (non-empty).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + f * (next - sorted[i]),
        None => sorted[i],
    }
}

/// The median of the finite values.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    quantile(values, 0.5)
}

/// For every sample i, the index range `lo..=hi` of the samples within ±`half_width` of
/// it (times `t` non-decreasing): the windows of the local slopes below.
fn windows(t: &[f64], half_width: f64) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    let n = t.len();
    let (mut lo, mut hi) = (0, 0);
    (0..n).map(move |i| {
        while t[i] - t[lo] > half_width {
            lo += 1;
        }
        while hi + 1 < n && t[hi + 1] - t[i] <= half_width {
            hi += 1;
        }
        (i, lo, hi)
    })
}

/// The least-squares slope of y over t[lo..=hi]; NaN for fewer than two distinct times.
fn linear_slope(t: &[f64], y: &[f64], lo: usize, hi: usize) -> f64 {
    let w = lo..=hi;
    let m = (hi - lo + 1) as f64;
    let tm = t[w.clone()].iter().sum::<f64>() / m;
    let ym = y[w.clone()].iter().sum::<f64>() / m;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for j in w {
        sxy += (t[j] - tm) * (y[j] - ym);
        sxx += (t[j] - tm) * (t[j] - tm);
    }
    if sxx > 0.0 {
        sxy / sxx
    } else {
        f64::NAN
    }
}

/// dy/dt at every sample: the least-squares slope of y over the samples within
/// ±`half_width` of it (times `t` non-decreasing). NaN where the window holds fewer than
/// two distinct times.
pub fn window_slope(t: &[f64], y: &[f64], half_width: f64) -> Vec<f64> {
    let n = t.len().min(y.len());
    windows(&t[..n], half_width)
        .map(|(_, lo, hi)| linear_slope(t, y, lo, hi))
        .collect()
}

/// dy/dt at every sample from a local quadratic least-squares fit over the samples within
/// ±`half_width` (the slope at the sample itself, so a window made lopsided by irregular
/// time stamps or the ends of the series does not bias it on a curved signal); the
/// linear slope where the window holds fewer than 4 samples or the fit is singular.
pub fn window_quadratic_slope(t: &[f64], y: &[f64], half_width: f64) -> Vec<f64> {
    window_quadratic(t, y, half_width)
        .into_iter()
        .map(|d| d[0])
        .collect()
}

/// The first and second derivatives of y at each sample from the local quadratic
/// least-squares fit over ±`half_width` (as [`window_quadratic_slope`]); the second is NaN
/// where the window holds fewer than four samples or the fit is singular (the slope is
/// then the linear one).
pub fn window_quadratic(t: &[f64], y: &[f64], half_width: f64) -> Vec<[f64; 2]> {
    let n = t.len().min(y.len());
    let h = half_width;
    windows(&t[..n], half_width)
        .map(|(i, lo, hi)| {
            if hi + 1 - lo < 4 {
                return [linear_slope(t, y, lo, hi), f64::NAN];
            }
            // Normal equations in τ = (t − t_i)/h.
            let mut m = [[0.0f64; 3]; 3];
            let mut b = [0.0f64; 3];
            for j in lo..=hi {
                let tau = (t[j] - t[i]) / h;
                let f = [1.0, tau, tau * tau];
                for r in 0..3 {
                    for c in 0..3 {
                        m[r][c] += f[r] * f[c];
                    }
                    b[r] += f[r] * y[j];
                }
            }
            match solve3(m, b) {
                Some(x) => [x[1] / h, 2.0 * x[2] / (h * h)],
                None => [linear_slope(t, y, lo, hi), f64::NAN],
            }
        })
        .collect()
}

/// The first and second derivatives of y at each sample from a local quartic
/// least-squares fit over ±`half_width` (in the interior, a second derivative whose bias
/// is of fourth order in the half-width, the quadratic's of second); NaN where the window
/// holds fewer than seven samples or the fit is singular.
pub fn window_quartic(t: &[f64], y: &[f64], half_width: f64) -> Vec<[f64; 2]> {
    let n = t.len().min(y.len());
    let h = half_width;
    windows(&t[..n], half_width)
        .map(|(i, lo, hi)| {
            if hi + 1 - lo < 7 {
                return [f64::NAN, f64::NAN];
            }
            // Normal equations in τ = (t − t_i)/h: Σ τ^(r+c) and Σ τ^r·y.
            let mut pw = [0.0f64; 9];
            let mut b = [0.0f64; 5];
            for j in lo..=hi {
                let tau = (t[j] - t[i]) / h;
                let mut p = 1.0;
                for (k, q) in pw.iter_mut().enumerate() {
                    *q += p;
                    if k < 5 {
                        b[k] += p * y[j];
                    }
                    p *= tau;
                }
            }
            let mut m: Vec<Vec<f64>> = (0..5)
                .map(|r| {
                    let mut row: Vec<f64> = (0..5).map(|c| pw[r + c]).collect();
                    row.push(b[r]);
                    row
                })
                .collect();
            match gauss_jordan(&mut m, 5) {
                Some(()) => {
                    let x1 = m[1][5] / m[1][1];
                    let x2 = m[2][5] / m[2][2];
                    [x1 / h, 2.0 * x2 / (h * h)]
                }
                None => [f64::NAN, f64::NAN],
            }
        })
        .collect()
}

/// Solves a 3×3 system by Cramer's rule; `None` when singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-12 || !d.is_finite() {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut a = m;
        for row in a.iter_mut().zip(&b) {
            row.0[k] = *row.1;
        }
        *xk = det(&a) / d;
    }
    Some(x)
}

/// The normal equations of rows·x ≈ b with weights w (all 1 when `None`), augmented by
/// `extra` zero columns: p rows of [AᵀWA | AᵀWb | 0…].
fn normal_equations(
    rows: &[Vec<f64>],
    b: Option<&[f64]>,
    w: Option<&[f64]>,
    extra: usize,
) -> Option<Vec<Vec<f64>>> {
    let p = rows.first()?.len();
    let mut m = vec![vec![0.0; p + 1 + extra]; p];
    for (i, r) in rows.iter().enumerate() {
        let wi = w.map_or(1.0, |w| w[i]);
        for j in 0..p {
            for k in 0..p {
                m[j][k] += wi * r[j] * r[k];
            }
            m[j][p] += wi * r[j] * b.map_or(0.0, |b| b[i]);
        }
    }
    Some(m)
}

/// Gauss–Jordan elimination with partial pivoting of the p×p left block of `m` (every
/// column right of it carried along); `None` when a pivot vanishes (a singular or
/// non-finite system). Row j then reads m[j][j]·x_j = the right-hand columns.
fn gauss_jordan(m: &mut [Vec<f64>], p: usize) -> Option<()> {
    let scale = (0..p).map(|j| m[j][j].abs()).fold(0.0, f64::max);
    for c in 0..p {
        let piv = (c..p).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[piv][c].is_nan() || m[piv][c].abs() <= 1e-13 * scale {
            return None;
        }
        m.swap(c, piv);
        let pivot = m[c].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r != c {
                let f = row[c] / pivot[c];
                for (x, q) in row.iter_mut().zip(&pivot).skip(c) {
                    *x -= f * q;
                }
            }
        }
    }
    Some(())
}

/// Least-squares x of rows·x ≈ b with weights w (all 1 when `None`): the normal
/// equations solved by Gaussian elimination with partial pivoting. `None` when the rows
/// do not determine x (a singular or non-finite system).
pub fn least_squares(rows: &[Vec<f64>], b: &[f64], w: Option<&[f64]>) -> Option<Vec<f64>> {
    let p = rows.first()?.len();
    let mut m = normal_equations(rows, Some(b), w, 0)?;
    gauss_jordan(&mut m, p)?;
    let x: Vec<f64> = (0..p).map(|j| m[j][p] / m[j][j]).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The diagonal of (AᵀA)⁻¹ of the rows A (the variances of a least-squares fit's
/// parameters per unit residual variance); `None` when AᵀA is singular.
pub fn gram_inverse_diag(rows: &[Vec<f64>]) -> Option<Vec<f64>> {
    let p = rows.first()?.len();
    let mut m = normal_equations(rows, None, None, p)?;
    for (j, row) in m.iter_mut().enumerate() {
        row[p + 1 + j] = 1.0;
    }
    gauss_jordan(&mut m, p)?;
    let d: Vec<f64> = (0..p).map(|j| m[j][p + 1 + j] / m[j][j]).collect();
    d.iter().all(|v| v.is_finite() && *v >= 0.0).then_some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quartic is its own local quartic fit, at a sample in the middle of its window and
    /// at the ends where the window is lopsided, on irregular times; a quadratic fit of the
    /// same series reads its second derivative off by the quartic term's share.
    #[test]
    fn a_local_quartic_recovers_a_quartic_and_a_quadratic_does_not() {
        let t: Vec<f64> = (0..200)
            .map(|k| k as f64 * 0.01 + 0.003 * ((k * 7) % 5) as f64)
            .collect();
        let f = |t: f64| 1.0 + 2.0 * t - 3.0 * t * t + 0.5 * t.powi(3) + 4.0 * t.powi(4);
        let d1 = |t: f64| 2.0 - 6.0 * t + 1.5 * t * t + 16.0 * t.powi(3);
        let d2 = |t: f64| -6.0 + 3.0 * t + 48.0 * t * t;
        let y: Vec<f64> = t.iter().map(|t| f(*t)).collect();
        let q = window_quartic(&t, &y, 0.2);
        for i in [0, 100, 199] {
            assert!((q[i][0] - d1(t[i])).abs() < 1e-6, "{i}: {:?}", q[i]);
            assert!((q[i][1] - d2(t[i])).abs() < 1e-5, "{i}: {:?}", q[i]);
        }
        let quad = window_quadratic(&t, &y, 0.2);
        assert!((quad[100][1] - d2(t[100])).abs() > 0.1, "{:?}", quad[100]);
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [3.0, 1.0, f64::NAN, 2.0, 4.0];
        assert_eq!(quantile(v, 0.0), Some(1.0));
        assert_eq!(quantile(v, 1.0), Some(4.0));
        assert_eq!(quantile(v, 0.5), Some(2.5));
        assert!((quantile(v, 0.9).unwrap() - 3.7).abs() < 1e-12);
        assert_eq!(quantile([f64::NAN], 0.5), None);
        assert_eq!(median([5.0]), Some(5.0));
    }

    #[test]
    fn window_slope_of_a_parabola_is_its_derivative() {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t * t + 2.0 * t).collect();
        let d = window_slope(&t, &y, 0.105);
        // A symmetric window is exact for a parabola; the ends are one-sided.
        for i in 10..190 {
            assert!((d[i] - (6.0 * t[i] + 2.0)).abs() < 1e-9, "{i}: {}", d[i]);
        }
        assert!(window_slope(&[1.0], &[2.0], 0.1)[0].is_nan());
    }

    #[test]
    fn least_squares_recovers_a_model_and_refuses_a_singular_one() {
        let rows: Vec<Vec<f64>> = (1..20)
            .map(|i| vec![1.0 / i as f64, (i * i) as f64, 1.0])
            .collect();
        let b: Vec<f64> = rows
            .iter()
            .map(|r| 4.0 * r[0] - 0.5 * r[1] + 2.0 * r[2])
            .collect();
        let x = least_squares(&rows, &b, None).unwrap();
        for (a, e) in x.iter().zip([4.0, -0.5, 2.0]) {
            assert!((a - e).abs() < 1e-9, "{x:?}");
        }
        let w = vec![2.0; rows.len()];
        let xw = least_squares(&rows, &b, Some(&w)).unwrap();
        assert!((xw[1] + 0.5).abs() < 1e-9);
        let same: Vec<Vec<f64>> = (0..5).map(|_| vec![1.0, 2.0]).collect();
        assert!(least_squares(&same, &[1.0; 5], None).is_none());
    }
}
