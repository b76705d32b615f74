//! The closed path of a heading profile: positions from heading increments along a lap
//! (midpoint heading per step), with the small closing gap between the lap's end and its
//! start spread linearly over the lap. The simulator builds its tracks with it and the
//! Rerun track map draws a lap without x/y from its curvature. Also the unwrapping of a
//! heading series (GPS headings into a continuous angle).

/// Positions at the n nodes of a closed lap with spacing `step`, from the heading change
/// `dtheta[k]` over step k (node k to node k+1). Node 0 is at the origin with heading 0;
/// the gap left at node n is removed by shifting node k by k/n of it.
pub fn closed_path(step: f64, dtheta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = dtheta.len();
    let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
    if n == 0 {
        return (x, y);
    }
    let mut psi = 0.0;
    for k in 1..n {
        let mid = psi + 0.5 * dtheta[k - 1];
        x[k] = x[k - 1] + step * mid.cos();
        y[k] = y[k - 1] + step * mid.sin();
        psi += dtheta[k - 1];
    }
    let mid = psi + 0.5 * dtheta[n - 1];
    let (gx, gy) = (x[n - 1] + step * mid.cos(), y[n - 1] + step * mid.sin());
    for k in 0..n {
        let f = k as f64 / n as f64;
        x[k] -= gx * f;
        y[k] -= gy * f;
    }
    (x, y)
}

/// Unwraps angles in place: each finite value is moved by whole turns to within ±π of the
/// previous finite one; non-finite values are left as they are (and skipped).
pub fn unwrap_angles(psi: &mut [f64]) {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut last: Option<f64> = None;
    for p in psi.iter_mut().filter(|p| p.is_finite()) {
        if let Some(l) = last {
            *p = l + (*p - l + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
        }
        last = Some(*p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_heading_change_closes_a_circle() {
        // A circle of radius 100 m on 400 steps.
        let n = 400;
        let step = 2.0 * std::f64::consts::PI * 100.0 / n as f64;
        let (x, y) = closed_path(step, &vec![step / 100.0; n]);
        // Centre of the left-turning circle through the origin heading east: (0, 100).
        for (px, py) in x.iter().zip(&y) {
            let r = px.hypot(py - 100.0);
            assert!((r - 100.0).abs() < 0.05, "radius {r}");
        }
    }
}
