//! The velocity-dependent g-g envelope of the paper (Section III):
//! a_lat,max(v) = c1·v² + c2·v + c3, upper half-ellipse with half-axes
//! (a_lat,max, r⁺·a_lat,max) for a_p ≥ 0 and lower half with r⁻ for a_p < 0.
//!
//! One shape beyond the paper's, for cars whose combined grip reaches past the
//! half-ellipses (corner exits at the driven wheels' traction limit): with ρ > 1 each half
//! is the box of the pure limits, |a_lat| ≤ a_lat,max and |a_p| ≤ r±·a_lat,max, cut by the
//! wider ellipse of radius ρ in the normalised plane, (a_lat/A)² + (a_p/(r±A))² ≤ ρ². It is
//! convex and SOC-representable (one cone and linear rows per half), so Problem 1 stays an
//! exact SOCP. ρ = 1 is the paper's half-ellipse (the box is then redundant).
//!
//! Submodules: [`distance`] (exact δ to a half-ellipse), [`fit`] (Problem 2 by
//! Nelder–Mead, with bounds and an optional robust loss), [`check`] (does an envelope
//! describe its data, band by band), [`kappa`] (1-D grip scaling κ of eq. 65),
//! [`evidence`] (tables behind the paper's Figs. 7 and 8), [`io`] (GL CSV, envelope
//! JSON), [`choice`] (which envelope a study uses: fitted, read, κ-scaled) and [`synth`]
//! (deterministic synthetic g-g samples for tests and benchmarks).

pub mod check;
pub mod choice;
pub mod distance;
pub mod evidence;
pub mod fit;
pub mod io;
pub mod kappa;
pub mod synth;

pub use check::{check_envelope, BandCheck, CheckOptions, EnvelopeCheck};
pub use choice::{choose_envelope, EnvelopeChoice, EnvelopeRequest};
pub use distance::{ellipse_distance, gg_distance, normalised_radius};
pub use evidence::{fit_evidence, EvidenceOptions, FitEvidence};
pub use fit::{
    fit, objective, FitBounds, FitOptions, FitReport, FitVerdict, Loss, ShapeKind, SpeedKind,
};
pub use io::{
    envelope_json, fit_gl_file, read_envelope_json, read_gl_csv, write_envelope_json, write_gl_csv,
};
pub use kappa::{fit_kappa, KappaOptions, KappaReport};

use serde::{Deserialize, Serialize};

/// One sample of the grip-limited set GL: a point of the g-g diagram at its speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GlPoint {
    /// Lateral acceleration [m/s²] (> 0 in left-hand corners).
    pub a_lat: f64,
    /// Propulsive acceleration a_p = a_long + F_d/m [m/s²].
    pub a_p: f64,
    /// Speed [m/s].
    pub v: f64,
}

/// The five envelope parameters {c1, c2, c3, r⁺, r⁻} (envelope JSON of DESIGN.md) and the
/// combined radius ρ of the shape (1, the paper's half-ellipses, unless a fit found the
/// data reach past them; the JSON has `"rho"` only when it is not 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    pub c1: f64,
    pub c2: f64,
    pub c3: f64,
    pub r_pos: f64,
    pub r_neg: f64,
    /// The combined radius ρ ∈ [1, √2]: each half is the box of the pure limits cut by the
    /// ellipse (a_lat/A)² + (a_p/(r±A))² ≤ ρ²; 1 is the paper's half-ellipse.
    #[serde(default = "paper_rho", skip_serializing_if = "is_paper_rho")]
    pub rho: f64,
}

/// The paper's shape: ρ = 1.
pub const PAPER_RHO: f64 = 1.0;

/// The largest combined radius: at √2 the ellipse passes through the box's corners, so
/// the shape is the box itself.
pub const MAX_RHO: f64 = std::f64::consts::SQRT_2;

/// How far past the box's edge |a_lat| = a_lat,max a point still counts as on it, in
/// parts of a_lat,max: the rounding of a corner speed (`sim::qss::corner_speed`).
const EDGE_TOLERANCE: f64 = 1e-9;

fn paper_rho() -> f64 {
    PAPER_RHO
}

fn is_paper_rho(rho: &f64) -> bool {
    *rho == PAPER_RHO
}

/// What makes an envelope unusable (the first one found, in field order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EnvelopeFault {
    /// The named parameter is not a finite number.
    NotFinite(&'static str),
    /// The combined radius ρ is outside [1, √2] (its value).
    RhoOutOfRange(f64),
    /// The named ratio r± is not > 0 (its value).
    NotPositive(&'static str, f64),
    /// Outside the exactness domain of Problem 1's SOCP: c2 < 0 (its value), so a lower
    /// speed at the same kinetic energy would raise a_lat,max(v) = 2c1E + c2v + c3 and the
    /// optimum would gain from E > v²/2: relaxations (5) and (13) would not be exact.
    NotExact(&'static str, f64),
}

/// Why a combined radius outside its range is refused, in words.
pub const RHO_RANGE: &str =
    "must be in [1, √2] (1: the paper's half-ellipses; √2: the box of the pure limits)";

/// Why an envelope outside the SOCP's exactness domain is refused, in words.
pub const EXACTNESS: &str = "must be ≥ 0: with c2 < 0 a lower speed at the same kinetic energy raises a_lat,max = 2c1·E + c2·v + c3, so Problem 1's optimum gains from E > v²/2 and its relaxations (5) and (13) are not exact (the SOCP's exactness domain is c2 ≥ 0)";

impl Envelope {
    /// None when every parameter is finite, r⁺, r⁻ > 0 and c2 ≥ 0 (the exactness domain
    /// of Problem 1's SOCP).
    pub fn fault(&self) -> Option<EnvelopeFault> {
        let fields = [
            ("c1", self.c1),
            ("c2", self.c2),
            ("c3", self.c3),
            ("r_pos", self.r_pos),
            ("r_neg", self.r_neg),
            ("rho", self.rho),
        ];
        if let Some(&(name, _)) = fields.iter().find(|(_, x)| !x.is_finite()) {
            return Some(EnvelopeFault::NotFinite(name));
        }
        if let Some(f) = fields[3..5]
            .iter()
            .find(|(_, x)| *x <= 0.0)
            .map(|&(name, x)| EnvelopeFault::NotPositive(name, x))
        {
            return Some(f);
        }
        if !(PAPER_RHO..=MAX_RHO).contains(&self.rho) {
            return Some(EnvelopeFault::RhoOutOfRange(self.rho));
        }
        (self.c2 < 0.0).then_some(EnvelopeFault::NotExact("c2", self.c2))
    }

    /// Maximum lateral acceleration at speed v [m/s²].
    pub fn a_lat_max(&self, v: f64) -> f64 {
        self.c1 * v * v + self.c2 * v + self.c3
    }

    /// Grip scaling of paper eq. 65: κ multiplies c1, c2, c3 and leaves r⁺, r⁻.
    pub fn scaled(&self, kappa: f64) -> Envelope {
        Envelope {
            c1: self.c1 * kappa,
            c2: self.c2 * kappa,
            c3: self.c3 * kappa,
            ..*self
        }
    }

    /// Largest propulsive acceleration available at (v, a_lat): r⁺·a_max·√(1 − (a_lat/a_max)²)
    /// on the paper's shape (r⁺·a_max·min(1, √(ρ² − (a_lat/a_max)²)) with ρ, which is
    /// r⁺·a_max·√(ρ² − 1) on the box's edge |a_lat| = a_max), 0 when |a_lat| > a_max.
    pub fn a_p_max(&self, v: f64, a_lat: f64) -> f64 {
        self.r_pos * self.half_width(v, a_lat)
    }

    /// Largest deceleration (a positive number) available at (v, a_lat).
    pub fn a_p_min_abs(&self, v: f64, a_lat: f64) -> f64 {
        self.r_neg * self.half_width(v, a_lat)
    }

    fn half_width(&self, v: f64, a_lat: f64) -> f64 {
        let amax = self.a_lat_max(v);
        if amax <= 0.0 {
            return 0.0;
        }
        let q = (a_lat / amax).abs();
        // On the box's edge |x| = 1 (to rounding: a node at its corner speed sits on it)
        // the half-width is the corner's, a_max·√(ρ² − 1): nil on the paper's shape, and
        // what Problem 1's cones allow there on the combined one.
        if q > 1.0 + EDGE_TOLERANCE {
            return 0.0;
        }
        let q = q.min(1.0);
        amax * (self.rho * self.rho - q * q).max(0.0).sqrt().min(1.0)
    }

    /// Whether the shape is the paper's half-ellipses (ρ = 1).
    pub fn is_paper_shape(&self) -> bool {
        self.rho == PAPER_RHO
    }

    /// The shape in words, for reports: "half-ellipses" or "box ∩ ellipse, ρ = 1.123".
    pub fn shape_name(&self) -> String {
        if self.is_paper_shape() {
            "half-ellipses".into()
        } else {
            format!("box ∩ ellipse, ρ = {:.3}", self.rho)
        }
    }

    /// The gauge of the shape at a point of the normalised plane (x = a_lat/A,
    /// y = a_p/(r±·A)): the factor by which the shape must grow to reach the point, < 1
    /// inside and > 1 outside. √(x² + y²) on the paper's shape, max(|x|, |y|, √(x² + y²)/ρ)
    /// with ρ.
    pub fn gauge(&self, x: f64, y: f64) -> f64 {
        let r = x.hypot(y);
        if self.is_paper_shape() {
            r
        } else {
            x.abs().max(y.abs()).max(r / self.rho)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::synth::REFERENCE_ENVELOPE;
    use super::*;

    #[test]
    fn fault_names_the_first_bad_field() {
        assert_eq!(REFERENCE_ENVELOPE.fault(), None);
        let e = Envelope {
            c2: f64::NAN,
            r_pos: -1.0,
            ..REFERENCE_ENVELOPE
        };
        assert_eq!(e.fault(), Some(EnvelopeFault::NotFinite("c2")));
        let e = Envelope {
            r_neg: 0.0,
            ..REFERENCE_ENVELOPE
        };
        assert_eq!(e.fault(), Some(EnvelopeFault::NotPositive("r_neg", 0.0)));
        let e = Envelope {
            r_pos: -0.5,
            r_neg: f64::INFINITY,
            ..REFERENCE_ENVELOPE
        };
        assert_eq!(e.fault(), Some(EnvelopeFault::NotFinite("r_neg")));
        // Issue 21: the fit of a real AiM lap gave c2 = -0.076, which Problem 1 cannot
        // solve exactly.
        let e = Envelope {
            c2: -0.076,
            ..REFERENCE_ENVELOPE
        };
        assert_eq!(e.fault(), Some(EnvelopeFault::NotExact("c2", -0.076)));
        for rho in [0.99, 1.5, f64::NAN] {
            let e = Envelope {
                rho,
                ..REFERENCE_ENVELOPE
            };
            assert!(
                matches!(e.fault(), Some(EnvelopeFault::RhoOutOfRange(_)))
                    || (rho.is_nan() && e.fault() == Some(EnvelopeFault::NotFinite("rho")))
            );
        }
    }

    #[test]
    fn the_combined_shape_is_the_box_cut_by_the_wider_ellipse() {
        let e = Envelope {
            rho: 1.2,
            ..REFERENCE_ENVELOPE
        };
        let v = 40.0;
        let a = e.a_lat_max(v);
        // Pure limits unchanged; at a_lat = 0.6·A the ellipse of radius 1.2 allows
        // √(1.44 − 0.36) = 1.039 > 1, so the box caps it at r⁺·A.
        assert!((e.a_p_max(v, 0.0) - e.r_pos * a).abs() < 1e-12);
        assert!((e.a_p_max(v, 0.6 * a) - e.r_pos * a).abs() < 1e-12);
        // At 0.9·A the ellipse binds: √(1.44 − 0.81).
        assert!((e.a_p_min_abs(v, 0.9 * a) - e.r_neg * a * 0.63f64.sqrt()).abs() < 1e-12);
        assert_eq!(e.a_p_max(v, 1.01 * a), 0.0);
        // On the box's edge, to rounding, the corner still drives and brakes by
        // √(1.44 − 1) of the pure limits; the paper's shape has nothing left there.
        for q in [1.0, 1.0 + 1e-12, -1.0] {
            assert!((e.a_p_max(v, q * a) - e.r_pos * a * 0.44f64.sqrt()).abs() < 1e-12);
            assert!((e.a_p_min_abs(v, q * a) - e.r_neg * a * 0.44f64.sqrt()).abs() < 1e-12);
            assert_eq!(
                REFERENCE_ENVELOPE.a_p_max(v, q * REFERENCE_ENVELOPE.a_lat_max(v)),
                0.0
            );
        }
        // The gauge: the box's sides, and the ellipse on the diagonal.
        assert!((e.gauge(1.0, 0.5) - 1.0).abs() < 1e-12);
        assert!((e.gauge(0.9, 0.9) - 0.9 * 2f64.sqrt() / 1.2).abs() < 1e-12);
        assert!((REFERENCE_ENVELOPE.gauge(0.6, 0.8) - 1.0).abs() < 1e-12);
        // JSON: "rho" only when not the paper's, read back exactly.
        let text = io::envelope_json(&e);
        assert!(text.ends_with(",\"rho\":1.2}"), "{text}");
        assert_eq!(serde_json::from_str::<Envelope>(&text).unwrap(), e);
        assert!(!io::envelope_json(&REFERENCE_ENVELOPE).contains("rho"));
        let paper: Envelope =
            serde_json::from_str(&io::envelope_json(&REFERENCE_ENVELOPE)).unwrap();
        assert_eq!(paper, REFERENCE_ENVELOPE);
    }
}
