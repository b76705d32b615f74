//! Path curvature γ(s) of a lap by three methods — a_lat/v² (default), yaw_rate/v, and the
//! x/y path — each smoothed over distance with a periodic Gaussian kernel (the lap is
//! closed) and guarded at low speed, where γ = a_lat/v² and yaw_rate/v are not trusted.
//! Also the curvature and length of a closed x/y polyline (circuit geometry files).

use std::fmt;

use serde::{Deserialize, Serialize};

use super::segment::LapSamples;
use crate::csvio::CsvTable;
use crate::error::{Error, Result};
use crate::ingest::Signal;
use crate::numeric::{interp, smooth};

/// Where γ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CurvatureSource {
    /// γ = a_lat / v².
    ALat,
    /// γ = yaw_rate / v.
    YawRate,
    /// γ from the x/y path.
    Xy,
}

impl fmt::Display for CurvatureSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CurvatureSource::ALat => "a-lat",
            CurvatureSource::YawRate => "yaw-rate",
            CurvatureSource::Xy => "xy",
        })
    }
}

impl std::str::FromStr for CurvatureSource {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "a-lat" => Ok(CurvatureSource::ALat),
            "yaw-rate" => Ok(CurvatureSource::YawRate),
            "xy" => Ok(CurvatureSource::Xy),
            _ => Err(format!(
                "unknown curvature source '{s}' (expected a-lat, yaw-rate or xy)"
            )),
        }
    }
}

impl CurvatureSource {
    /// The names on the command line and in reports.
    pub const NAMES: [&'static str; 3] = ["a-lat", "yaw-rate", "xy"];

    /// Default smoothing σ [m]: positions need more than accelerations.
    pub fn default_smoothing_m(self) -> f64 {
        match self {
            CurvatureSource::ALat | CurvatureSource::YawRate => 4.0,
            CurvatureSource::Xy => 8.0,
        }
    }
}

/// σ of the light smoothing used to measure the length of an x/y path [m].
pub const XY_LENGTH_SIGMA_M: f64 = 2.0;

/// Settings of the curvature reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvatureOptions {
    pub source: CurvatureSource,
    /// σ of the Gaussian smoothing kernel [m]; `None` = the source's default.
    pub smoothing_m: Option<f64>,
    /// Samples below this speed do not contribute (a_lat and yaw-rate methods) [m/s].
    pub min_speed_mps: f64,
}

impl Default for CurvatureOptions {
    fn default() -> Self {
        CurvatureOptions {
            source: CurvatureSource::ALat,
            smoothing_m: None,
            min_speed_mps: 10.0,
        }
    }
}

/// What was done, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct CurvatureReport {
    pub source: CurvatureSource,
    pub smoothing_m: f64,
    pub min_speed_mps: f64,
    /// Samples not used (below the speed floor).
    pub excluded_samples: usize,
    /// RMS of γ on the grid [1/m].
    pub rms_1pm: f64,
    /// Length of the smoothed x/y path (x/y method only) [m].
    pub xy_length_m: Option<f64>,
}

/// γ at the grid positions `grid_s` of a lap.
pub fn lap_curvature(
    lap: &LapSamples,
    grid_s: &[f64],
    opts: &CurvatureOptions,
    path: &std::path::Path,
) -> Result<(Vec<f64>, CurvatureReport)> {
    let h = opts
        .smoothing_m
        .unwrap_or(opts.source.default_smoothing_m());
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::Usage(format!(
            "curvature smoothing must be > 0 m, got {h}"
        )));
    }
    let period = lap.length_m;
    let v = lap.col(Signal::Speed).unwrap_or(&[]);
    // The closing sample repeats the start of the next lap: leave it out.
    let n = lap.s.len().saturating_sub(1);
    let need = |sig: Signal| {
        lap.col(sig).ok_or_else(|| {
            Error::input(
                path,
                sig.key(),
                format!(
                    "--curvature-source {} needs the {} signal, which is not mapped/present",
                    opts.source,
                    sig.key()
                ),
            )
        })
    };
    let mut excluded = 0;
    let mut xy_len = None;
    let gamma = match opts.source {
        CurvatureSource::ALat | CurvatureSource::YawRate => {
            let (num, pow) = match opts.source {
                CurvatureSource::ALat => (need(Signal::AccelLat)?, 2),
                _ => (need(Signal::YawRate)?, 1),
            };
            let raw: Vec<f64> = (0..n)
                .map(|i| {
                    if v[i] >= opts.min_speed_mps {
                        num[i] / v[i].powi(pow)
                    } else {
                        excluded += 1;
                        f64::NAN
                    }
                })
                .collect();
            smooth::periodic(&lap.s[..n], &raw, period, grid_s, h)
        }
        CurvatureSource::Xy => {
            let x = need(Signal::X)?;
            let y = need(Signal::Y)?;
            // Close the small gap between the lap's end and start positions.
            let gx = x[n] - x[0];
            let gy = y[n] - y[0];
            let xc: Vec<f64> = (0..n).map(|i| x[i] - gx * lap.s[i] / period).collect();
            let yc: Vec<f64> = (0..n).map(|i| y[i] - gy * lap.s[i] / period).collect();
            let curve = xy_curve(&lap.s[..n], &xc, &yc, period, h, 1.0);
            // Smoothing shortens a curve by about σ²γ²/2: measure the length on a lightly
            // smoothed copy, which still averages out the position noise.
            xy_len = Some(
                xy_curve(&lap.s[..n], &xc, &yc, period, h.min(XY_LENGTH_SIGMA_M), 1.0).length_m,
            );
            let g: Vec<f64> = grid_s
                .iter()
                .map(|&q| interp::periodic(&curve.s, &curve.gamma, period, q))
                .collect();
            g
        }
    };
    if gamma.iter().all(|g| g.is_nan()) {
        return Err(Error::input(
            path,
            opts.source.to_string(),
            format!(
                "no sample above the {} m/s speed floor to compute curvature from",
                opts.min_speed_mps
            ),
        ));
    }
    let rms = (gamma.iter().map(|g| g * g).sum::<f64>() / gamma.len() as f64).sqrt();
    Ok((
        gamma,
        CurvatureReport {
            source: opts.source,
            smoothing_m: h,
            min_speed_mps: opts.min_speed_mps,
            excluded_samples: excluded,
            rms_1pm: rms,
            xy_length_m: xy_len,
        },
    ))
}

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
        Ok(Polyline { x, y })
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
