//! The curvature and length of a closed x/y curve: a lap's smoothed path (the x/y
//! curvature source) or a circuit polyline (track geometry files).

use crate::csvio::CsvTable;
use crate::error::{Error, Result};
use crate::numeric::{interp, smooth};

/// A smoothed closed x/y curve on a uniform fine grid.
#[derive(Debug, Clone)]
pub struct XyCurve {
    /// Positions of the fine grid in the input's parameter (0..period) [m].
    pub s: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Signed curvature (left positive) [1/m].
    pub gamma: Vec<f64>,
    /// Length of the smoothed closed curve [m].
    pub length_m: f64,
}

impl XyCurve {
    /// The same closed curve re-parametrised by its own arc length: uniform positions
    /// s_k = k·(L/n), n = round(L/`step`), with γ, x and y interpolated there, and
    /// `length_m` = L (so that positions advance exactly with s).
    pub fn by_arc_length(&self, step: f64) -> XyCurve {
        let m = self.s.len();
        let mut arc = vec![0.0; m + 1];
        for k in 0..m {
            let q = (k + 1) % m;
            arc[k + 1] = arc[k] + (self.x[q] - self.x[k]).hypot(self.y[q] - self.y[k]);
        }
        let length = arc[m];
        let n = (length / step).round() as usize;
        let step = length / n as f64;
        let close = |v: &[f64]| -> Vec<f64> {
            let mut w = v.to_vec();
            w.push(v[0]);
            w
        };
        let at: Vec<f64> = (0..n).map(|k| k as f64 * step).collect();
        XyCurve {
            gamma: interp::linear(&arc, &close(&self.gamma), &at),
            x: interp::linear(&arc, &close(&self.x), &at),
            y: interp::linear(&arc, &close(&self.y), &at),
            s: at,
            length_m: length,
        }
    }
}

/// Smooths a closed x(s), y(s) with Gaussian σ = `h` onto a grid of about `step`, and computes
/// its signed curvature (x'y'' − y'x'')/|r'|³ and length. `s` need not be arc length.
pub fn xy_curve(s: &[f64], x: &[f64], y: &[f64], period: f64, h: f64, step: f64) -> XyCurve {
    let m = ((period / step).round() as usize).max(8);
    let d = period / m as f64;
    let grid: Vec<f64> = (0..m).map(|k| k as f64 * d).collect();
    let xs = smooth::periodic(s, x, period, &grid, h);
    let ys = smooth::periodic(s, y, period, &grid, h);
    let mut gamma = vec![0.0; m];
    let mut length = 0.0;
    for k in 0..m {
        let (p, q) = ((k + m - 1) % m, (k + 1) % m);
        let dx = (xs[q] - xs[p]) / (2.0 * d);
        let dy = (ys[q] - ys[p]) / (2.0 * d);
        let ddx = (xs[q] - 2.0 * xs[k] + xs[p]) / (d * d);
        let ddy = (ys[q] - 2.0 * ys[k] + ys[p]) / (d * d);
        let sp = (dx * dx + dy * dy).sqrt();
        gamma[k] = if sp > 0.0 {
            (dx * ddy - dy * ddx) / sp.powi(3)
        } else {
            0.0
        };
        length += ((xs[q] - xs[k]).powi(2) + (ys[q] - ys[k]).powi(2)).sqrt();
    }
    XyCurve {
        s: grid,
        x: xs,
        y: ys,
        gamma,
        length_m: length,
    }
}

/// A closed circuit polyline (x_m, y_m, not repeating its first point).
#[derive(Debug, Clone)]
pub struct Polyline {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Polyline {
    /// Reads a CSV with columns `x_m` and `y_m` (other columns ignored; see [`CsvTable`]).
    /// A last row equal to the first is dropped.
    pub fn from_csv(path: &std::path::Path) -> Result<Polyline> {
        let table = CsvTable::read(path)?;
        let (ix, iy) = (table.column("x_m")?, table.column("y_m")?);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for row in table.rows() {
            x.push(row.number(ix)?);
            y.push(row.number(iy)?);
        }
        if x.len() < 8 {
            return Err(Error::input(
                path,
                "rows",
                "a closed circuit needs at least 8 points",
            ));
        }
        let n = x.len();
        if (x[n - 1] - x[0]).hypot(y[n - 1] - y[0]) < 1e-6 {
            x.pop();
            y.pop();
        }
        let line = Polyline { x, y };
        crate::lap::profile::check_lap_length(path, "x_m, y_m", line.arc_length().1)?;
        Ok(line)
    }

    /// Cumulative chord length at each point and the closed length.
    pub fn arc_length(&self) -> (Vec<f64>, f64) {
        let n = self.x.len();
        let mut s = vec![0.0; n];
        for i in 1..n {
            s[i] = s[i - 1] + (self.x[i] - self.x[i - 1]).hypot(self.y[i] - self.y[i - 1]);
        }
        let closed = s[n - 1] + (self.x[0] - self.x[n - 1]).hypot(self.y[0] - self.y[n - 1]);
        (s, closed)
    }

    /// The smoothed curve (x/y method) of the closed polyline.
    pub fn curve(&self, smoothing_m: f64, step_m: f64) -> XyCurve {
        let (s, len) = self.arc_length();
        xy_curve(&s, &self.x, &self.y, len, smoothing_m, step_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_curvature_and_length() {
        let r = 200.0;
        let n = 400;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                (r * a.cos(), r * a.sin())
            })
            .unzip();
        let p = Polyline { x, y };
        let c = p.curve(8.0, 1.0);
        let len = std::f64::consts::TAU * r;
        assert!((c.length_m / len - 1.0).abs() < 2e-3, "{}", c.length_m);
        for g in &c.gamma {
            assert!(
                (g * r - 1.0).abs() < 0.01,
                "{g} at {k}",
                k = c.gamma.iter().position(|x| x == g).unwrap()
            );
        }
    }

    #[test]
    fn circle_by_arc_length_has_the_curvature_of_its_turning_direction() {
        let r = 150.0;
        let m = 400;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..m)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
                (r * a.cos(), r * a.sin())
            })
            .unzip();
        let ccw = Polyline {
            x: x.clone(),
            y: y.clone(),
        };
        let c = ccw.curve(5.0, 1.0).by_arc_length(1.0);
        // Counter-clockwise = left-hand turn: γ > 0. The polygon is slightly shorter than
        // the circle; smoothing shrinks the radius a little.
        let len = c.length_m;
        assert!(
            (len - 2.0 * std::f64::consts::PI * r).abs() / len < 2e-3,
            "{len}"
        );
        assert!((c.s[1] * c.s.len() as f64 - len).abs() < 1e-9 * len);
        for gi in &c.gamma {
            assert!((gi - 1.0 / r).abs() < 0.01 / r, "{gi}");
        }
        let p = Polyline {
            x: x.into_iter().rev().collect(),
            y: y.into_iter().rev().collect(),
        };
        let c = p.curve(5.0, 1.0).by_arc_length(1.0);
        assert!(c.gamma.iter().all(|gi| (gi + 1.0 / r).abs() < 0.01 / r));
    }
}
