//! Fit evidence for a user, as plain tables (later stages plot and record them):
//! - the paper's Fig. 7: per velocity class, the g-g points of the class and both fitted
//!   half-ellipses sampled at the class's lower edge, centre and upper edge;
//! - the paper's Fig. 8: a_lat,max, a⁺_p,max = r⁺·a_lat,max and a⁻_p,max = −r⁻·a_lat,max
//!   against v on a speed grid, and every sample (|a_lat|, a_p, v) alongside the limits at
//!   its own speed.
//!
//! [`FitEvidence::write_csv`] writes each table as a CSV file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::distance::gg_distance;
use super::fit::normalised_radius;
use super::{Envelope, GlPoint};
use crate::csvio::to_csv_text;
use crate::{Error, Result};

/// How the evidence tables are sampled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvidenceOptions {
    /// Number of equal-width velocity classes over the data's speed range.
    pub n_classes: usize,
    /// Points per sampled half-ellipse.
    pub curve_points: usize,
    /// Points of the speed grid of the limit curves.
    pub speed_points: usize,
}

impl Default for EvidenceOptions {
    fn default() -> Self {
        EvidenceOptions {
            n_classes: 6,
            curve_points: 91,
            speed_points: 66,
        }
    }
}

/// One velocity class [v_lo, v_hi) (the last one closed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VelocityClass {
    pub class: usize,
    pub v_lo_mps: f64,
    pub v_hi_mps: f64,
    pub n_points: usize,
    /// Σ δ_i of the class's points [m/s²].
    pub objective: f64,
    /// Mean δ of the class's points (NaN when empty) [m/s²].
    pub mean_delta_mps2: f64,
}

/// A point of the g-g diagram with its class, δ and normalised radius ρ (> 1 outside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassPoint {
    pub class: usize,
    pub v_mps: f64,
    pub a_lat_mps2: f64,
    pub a_p_mps2: f64,
    pub delta_mps2: f64,
    pub rho: f64,
}

/// A sample of a fitted half-ellipse of a class at one reference speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassCurve {
    pub class: usize,
    /// "lo", "mid" or "hi": the class edge or centre the curve is drawn at.
    pub at: String,
    pub v_mps: f64,
    /// "pos" (a_p ≥ 0, r⁺) or "neg" (a_p ≤ 0, r⁻).
    pub half: String,
    pub a_lat_mps2: f64,
    pub a_p_mps2: f64,
}

/// The limits of the envelope at one speed (Fig. 8 curves).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimitRow {
    pub v_mps: f64,
    pub a_lat_max_mps2: f64,
    /// r⁺·a_lat,max.
    pub a_p_pos_max_mps2: f64,
    /// −r⁻·a_lat,max (negative, on the side of the braking samples).
    pub a_p_neg_max_mps2: f64,
}

/// A measured sample beside the limits at its own speed (Fig. 8 scatter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimitSample {
    pub v_mps: f64,
    pub a_lat_abs_mps2: f64,
    pub a_p_mps2: f64,
    pub a_lat_max_mps2: f64,
    pub a_p_pos_max_mps2: f64,
    pub a_p_neg_max_mps2: f64,
}

/// All evidence tables of one fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitEvidence {
    pub envelope: Envelope,
    pub classes: Vec<VelocityClass>,
    pub class_points: Vec<ClassPoint>,
    pub class_curves: Vec<ClassCurve>,
    pub limits: Vec<LimitRow>,
    pub samples: Vec<LimitSample>,
}

fn limits(env: &Envelope, v: f64) -> (f64, f64, f64) {
    let a = env.a_lat_max(v);
    (a, env.r_pos * a, -env.r_neg * a)
}

/// Build the evidence tables of `env` on `points` (empty tables for no points).
pub fn fit_evidence(env: &Envelope, points: &[GlPoint], opts: &EvidenceOptions) -> FitEvidence {
    let n_classes = opts.n_classes.max(1);
    let v_min = points.iter().map(|p| p.v).fold(f64::INFINITY, f64::min);
    let v_max = points.iter().map(|p| p.v).fold(f64::NEG_INFINITY, f64::max);
    let (v_min, v_max) = if points.is_empty() {
        (0.0, 0.0)
    } else {
        (v_min, v_max)
    };
    let width = (v_max - v_min) / n_classes as f64;
    let class_of = |v: f64| {
        if width > 0.0 {
            (((v - v_min) / width) as usize).min(n_classes - 1)
        } else {
            0
        }
    };
    let edge = |k: usize| v_min + width * k as f64;

    let class_points: Vec<ClassPoint> = points
        .iter()
        .map(|p| ClassPoint {
            class: class_of(p.v),
            v_mps: p.v,
            a_lat_mps2: p.a_lat,
            a_p_mps2: p.a_p,
            delta_mps2: gg_distance(env, p.a_lat, p.a_p, p.v),
            rho: normalised_radius(env, p),
        })
        .collect();

    let classes: Vec<VelocityClass> = (0..n_classes)
        .map(|k| {
            let (n, sum) = class_points
                .iter()
                .filter(|p| p.class == k)
                .fold((0usize, 0.0), |(n, s), p| (n + 1, s + p.delta_mps2));
            VelocityClass {
                class: k,
                v_lo_mps: edge(k),
                v_hi_mps: if k + 1 == n_classes {
                    v_max
                } else {
                    edge(k + 1)
                },
                n_points: n,
                objective: sum,
                mean_delta_mps2: if n > 0 { sum / n as f64 } else { f64::NAN },
            }
        })
        .collect();

    let m = opts.curve_points.max(2);
    let mut class_curves = Vec::new();
    if !points.is_empty() {
        for c in &classes {
            let at = [
                ("lo", c.v_lo_mps),
                ("mid", 0.5 * (c.v_lo_mps + c.v_hi_mps)),
                ("hi", c.v_hi_mps),
            ];
            for (name, v) in at {
                let a = env.a_lat_max(v).max(0.0);
                for (half, r, sign) in [("pos", env.r_pos, 1.0), ("neg", env.r_neg, -1.0)] {
                    for j in 0..m {
                        let t = std::f64::consts::PI * j as f64 / (m - 1) as f64;
                        // On the shape's boundary in the direction t of the normalised plane.
                        let g = env.gauge(t.cos(), t.sin());
                        class_curves.push(ClassCurve {
                            class: c.class,
                            at: name.into(),
                            v_mps: v,
                            half: half.into(),
                            a_lat_mps2: a * t.cos() / g,
                            a_p_mps2: sign * r * a * t.sin() / g,
                        });
                    }
                }
            }
        }
    }

    let ns = opts.speed_points.max(2);
    let limits_rows = if points.is_empty() {
        Vec::new()
    } else {
        (0..ns)
            .map(|j| {
                let v = v_min + (v_max - v_min) * j as f64 / (ns - 1) as f64;
                let (a, p, q) = limits(env, v);
                LimitRow {
                    v_mps: v,
                    a_lat_max_mps2: a,
                    a_p_pos_max_mps2: p,
                    a_p_neg_max_mps2: q,
                }
            })
            .collect()
    };
    let samples = points
        .iter()
        .map(|s| {
            let (a, p, q) = limits(env, s.v);
            LimitSample {
                v_mps: s.v,
                a_lat_abs_mps2: s.a_lat.abs(),
                a_p_mps2: s.a_p,
                a_lat_max_mps2: a,
                a_p_pos_max_mps2: p,
                a_p_neg_max_mps2: q,
            }
        })
        .collect();
    FitEvidence {
        envelope: *env,
        classes,
        class_points,
        class_curves,
        limits: limits_rows,
        samples,
    }
}

impl FitEvidence {
    /// Write the tables as `<stem>.gg_classes.csv`, `<stem>.gg_points.csv`,
    /// `<stem>.gg_curves.csv`, `<stem>.limits.csv` and `<stem>.limit_samples.csv` in
    /// `dir` (created if missing); returns the paths written.
    pub fn write_csv(&self, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut out = Vec::new();
        for (path, text) in self.csv_files(dir, stem)? {
            crate::atomic::write_bytes_atomic(&path, text.as_bytes())?;
            out.push(path);
        }
        Ok(out)
    }

    /// The tables of [`Self::write_csv`] as (path in `dir`, CSV text), not written.
    pub fn csv_files(&self, dir: &Path, stem: &str) -> Result<Vec<(PathBuf, String)>> {
        let mut out = Vec::new();
        let mut put = |name: &str, text: String| -> Result<()> {
            out.push((dir.join(format!("{stem}.{name}.csv")), text));
            Ok(())
        };
        let d = |x: f64| format!("{x:?}");
        put(
            "gg_classes",
            to_csv_text(
                &[
                    "class",
                    "v_lo_mps",
                    "v_hi_mps",
                    "n_points",
                    "objective",
                    "mean_delta_mps2",
                ],
                self.classes.iter().map(|c| {
                    vec![
                        c.class.to_string(),
                        d(c.v_lo_mps),
                        d(c.v_hi_mps),
                        c.n_points.to_string(),
                        d(c.objective),
                        num(c.mean_delta_mps2),
                    ]
                }),
            )?,
        )?;
        put(
            "gg_points",
            to_csv_text(
                &[
                    "class",
                    "v_mps",
                    "a_lat_mps2",
                    "a_p_mps2",
                    "delta_mps2",
                    "rho",
                ],
                self.class_points.iter().map(|p| {
                    vec![
                        p.class.to_string(),
                        d(p.v_mps),
                        d(p.a_lat_mps2),
                        d(p.a_p_mps2),
                        d(p.delta_mps2),
                        num(p.rho),
                    ]
                }),
            )?,
        )?;
        put(
            "gg_curves",
            to_csv_text(
                &["class", "at", "v_mps", "half", "a_lat_mps2", "a_p_mps2"],
                self.class_curves.iter().map(|c| {
                    vec![
                        c.class.to_string(),
                        c.at.to_string(),
                        d(c.v_mps),
                        c.half.to_string(),
                        d(c.a_lat_mps2),
                        d(c.a_p_mps2),
                    ]
                }),
            )?,
        )?;
        put(
            "limits",
            to_csv_text(
                &[
                    "v_mps",
                    "a_lat_max_mps2",
                    "a_p_pos_max_mps2",
                    "a_p_neg_max_mps2",
                ],
                self.limits.iter().map(|r| {
                    [
                        r.v_mps,
                        r.a_lat_max_mps2,
                        r.a_p_pos_max_mps2,
                        r.a_p_neg_max_mps2,
                    ]
                    .map(d)
                    .to_vec()
                }),
            )?,
        )?;
        put(
            "limit_samples",
            to_csv_text(
                &[
                    "v_mps",
                    "a_lat_abs_mps2",
                    "a_p_mps2",
                    "a_lat_max_mps2",
                    "a_p_pos_max_mps2",
                    "a_p_neg_max_mps2",
                ],
                self.samples.iter().map(|r| {
                    [
                        r.v_mps,
                        r.a_lat_abs_mps2,
                        r.a_p_mps2,
                        r.a_lat_max_mps2,
                        r.a_p_pos_max_mps2,
                        r.a_p_neg_max_mps2,
                    ]
                    .map(d)
                    .to_vec()
                }),
            )?,
        )?;
        Ok(out)
    }
}

/// A CSV number: empty for NaN/∞ (a missing value to every CSV reader).
fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;
    use crate::envelope::synth::{sample_points, SynthOptions};

    #[test]
    fn tables_are_consistent() {
        let env = REFERENCE_ENVELOPE;
        let pts = sample_points(
            &env,
            &SynthOptions {
                n: 600,
                ..SynthOptions::default()
            },
        );
        let ev = fit_evidence(&env, &pts, &EvidenceOptions::default());
        assert_eq!(ev.classes.len(), 6);
        assert_eq!(ev.classes.iter().map(|c| c.n_points).sum::<usize>(), 600);
        // Points on the envelope: δ = 0 and ρ = 1.
        assert!(ev
            .class_points
            .iter()
            .all(|p| p.delta_mps2 < 1e-9 && (p.rho - 1.0).abs() < 1e-9));
        // Every point lies inside its class's speed range.
        for p in &ev.class_points {
            let c = &ev.classes[p.class];
            assert!(p.v_mps >= c.v_lo_mps - 1e-9 && p.v_mps <= c.v_hi_mps + 1e-9);
        }
        // Curves lie on the ellipse of their speed and half.
        for c in &ev.class_curves {
            let r = if c.half == "pos" {
                env.r_pos
            } else {
                env.r_neg
            };
            let a = env.a_lat_max(c.v_mps);
            let g = (c.a_lat_mps2 / a).powi(2) + (c.a_p_mps2 / (r * a)).powi(2);
            assert!((g - 1.0).abs() < 1e-12);
            assert!(if c.half == "pos" {
                c.a_p_mps2 >= 0.0
            } else {
                c.a_p_mps2 <= 0.0
            });
        }
        assert_eq!(ev.class_curves.len(), 6 * 3 * 2 * 91);
        assert_eq!(ev.limits.len(), 66);
        assert!(ev
            .limits
            .iter()
            .all(|l| l.a_p_neg_max_mps2 < 0.0 && l.a_p_pos_max_mps2 > 0.0));
        assert_eq!(ev.samples.len(), 600);
    }

    #[test]
    fn writes_five_csv_files() {
        let env = Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 10.0,
            r_pos: 0.5,
            r_neg: 1.0,
            rho: 1.0,
        };
        let pts = sample_points(
            &env,
            &SynthOptions {
                n: 50,
                ..SynthOptions::default()
            },
        );
        let ev = fit_evidence(&env, &pts, &EvidenceOptions::default());
        let dir = std::env::temp_dir().join(format!("lapmcap-evidence-{}", std::process::id()));
        let files = ev.write_csv(&dir, "lap").unwrap();
        assert_eq!(files.len(), 5);
        let pts_csv = std::fs::read_to_string(dir.join("lap.gg_points.csv")).unwrap();
        assert_eq!(pts_csv.lines().count(), 51);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
