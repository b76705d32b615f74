//! Track descriptions for the simulator: a small TOML file of straights and constant-radius
//! arcs with clothoid transitions, or a closed x/y CSV (x_m, y_m). Both become a fine,
//! uniform distance grid with curvature, slope and positions.
//!
//! ```toml
//! name = "ring"
//! [[segment]]
//! kind = "straight"
//! length_m = 600.0
//! [[segment]]
//! kind = "arc"
//! radius_m = 80.0
//! angle_deg = 180.0      # > 0 left-hand, < 0 right-hand
//! transition_m = 40.0    # clothoid length at entry and at exit
//! ```

use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::lap::curvature::Polyline;

/// One piece of a track file.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Segment {
    Straight {
        length_m: f64,
        #[serde(default)]
        slope_rad: f64,
    },
    Arc {
        radius_m: f64,
        angle_deg: f64,
        #[serde(default)]
        transition_m: f64,
        #[serde(default)]
        slope_rad: f64,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackFile {
    name: String,
    segment: Vec<Segment>,
}

/// A closed track on a uniform fine grid.
#[derive(Debug, Clone)]
pub struct SimTrack {
    pub name: String,
    /// Grid spacing [m].
    pub step: f64,
    pub length_m: f64,
    /// Curvature, slope and position at s_k = k·step, k = 0..n-1.
    pub gamma: Vec<f64>,
    pub slope: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// Grid spacing of simulated tracks [m].
pub const STEP_M: f64 = 0.5;

impl SimTrack {
    /// Loads a `.toml` segment file or a `.csv` x/y polyline.
    pub fn load(path: &Path) -> Result<SimTrack> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => {
                let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
                let tf: TrackFile =
                    toml::from_str(&text).map_err(|e| Error::input(path, "track", e.message()))?;
                Self::from_segments(&tf.name, &tf.segment, path)
            }
            Some("csv") => {
                let p = Polyline::from_csv(path)?;
                let name = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                Ok(Self::from_polyline(&name, &p))
            }
            _ => Err(Error::input(
                path,
                "extension",
                "a track is a .toml segment file or a .csv x/y file",
            )),
        }
    }

    /// Builds the grid from segments; positions come from integrating the heading, with
    /// the closing gap spread linearly over the lap.
    pub fn from_segments(name: &str, segs: &[Segment], path: &Path) -> Result<SimTrack> {
        // Curvature as a function of s: list of (length, γ_start, γ_end, slope).
        let mut pieces: Vec<(f64, f64, f64, f64)> = Vec::new();
        let mut turn = 0.0;
        for (i, s) in segs.iter().enumerate() {
            let field = |f: &str| format!("segment[{i}].{f}");
            match *s {
                Segment::Straight {
                    length_m,
                    slope_rad,
                } => {
                    if !(length_m > 0.0 && length_m.is_finite()) {
                        return Err(Error::input(path, field("length_m"), "must be > 0"));
                    }
                    pieces.push((length_m, 0.0, 0.0, slope_rad));
                }
                Segment::Arc {
                    radius_m,
                    angle_deg,
                    transition_m,
                    slope_rad,
                } => {
                    if !(radius_m > 0.0 && radius_m.is_finite()) {
                        return Err(Error::input(path, field("radius_m"), "must be > 0"));
                    }
                    let k = angle_deg.signum() / radius_m;
                    let total = angle_deg.abs().to_radians() * radius_m;
                    let lc = total - transition_m;
                    if !(transition_m >= 0.0 && lc >= 0.0) {
                        return Err(Error::input(
                            path,
                            field("transition_m"),
                            format!(
                                "must lie in [0, {total:.1}] m (the arc's angle times its radius)"
                            ),
                        ));
                    }
                    if transition_m > 0.0 {
                        pieces.push((transition_m, 0.0, k, slope_rad));
                    }
                    if lc > 0.0 {
                        pieces.push((lc, k, k, slope_rad));
                    }
                    if transition_m > 0.0 {
                        pieces.push((transition_m, k, 0.0, slope_rad));
                    }
                    turn += angle_deg;
                }
            }
        }
        if pieces.is_empty() {
            return Err(Error::input(
                path,
                "segment",
                "a track needs at least one segment",
            ));
        }
        if (turn.abs() - 360.0).abs() > 1.0 {
            return Err(Error::input(
                path,
                "segment",
                format!("the arcs turn {turn:.1}°, a closed circuit turns ±360°"),
            ));
        }
        let length: f64 = pieces.iter().map(|p| p.0).sum();
        let length = crate::lap::profile::check_lap_length(path, "segment", length)?;
        let n = (length / STEP_M).round() as usize;
        let step = length / n as f64;
        let mut gamma = Vec::with_capacity(n);
        let mut slope = Vec::with_capacity(n);
        let (mut j, mut start) = (0usize, 0.0);
        for k in 0..n {
            let s = k as f64 * step;
            while j + 1 < pieces.len() && s >= start + pieces[j].0 {
                start += pieces[j].0;
                j += 1;
            }
            let (len, g0, g1, sl) = pieces[j];
            let f = ((s - start) / len).clamp(0.0, 1.0);
            gamma.push(g0 + (g1 - g0) * f);
            slope.push(sl);
        }
        // Heading scaled so it closes exactly at 2π, then positions with the gap spread.
        let total: f64 = gamma.iter().sum::<f64>() * step;
        let fix = if total.abs() > 0.0 {
            std::f64::consts::TAU * total.signum() / total
        } else {
            1.0
        };
        let dtheta: Vec<f64> = gamma.iter().map(|g| g * fix * step).collect();
        let (x, y) = crate::numeric::path::closed_path(step, &dtheta);
        Ok(SimTrack {
            name: name.to_string(),
            step,
            length_m: length,
            gamma,
            slope,
            x,
            y,
        })
    }

    /// Builds the grid from a closed polyline: the x/y method with σ = 6 m smoothing (the
    /// OpenStreetMap-derived lines are noisy), re-parametrised by the arc length of the
    /// smoothed curve so that positions advance exactly with s.
    pub fn from_polyline(name: &str, p: &Polyline) -> SimTrack {
        let c = p.curve(6.0, STEP_M).by_arc_length(STEP_M);
        let n = c.s.len();
        SimTrack {
            name: name.to_string(),
            step: c.length_m / n as f64,
            length_m: c.length_m,
            gamma: c.gamma,
            slope: vec![0.0; n],
            x: c.x,
            y: c.y,
        }
    }

    /// RMS curvature [1/m].
    pub fn rms_curvature(&self) -> f64 {
        (self.gamma.iter().map(|g| g * g).sum::<f64>() / self.gamma.len() as f64).sqrt()
    }

    /// Curvature at distance s (periodic, linear).
    pub fn gamma_at(&self, s: f64) -> f64 {
        let n = self.gamma.len();
        let q = s.rem_euclid(self.length_m) / self.step;
        let i = q.floor() as usize % n;
        let f = q - q.floor();
        self.gamma[i] * (1.0 - f) + self.gamma[(i + 1) % n] * f
    }
}
