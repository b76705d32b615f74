//! The velocity-dependent g-g envelope of the paper (Section III):
//! a_lat,max(v) = c1·v² + c2·v + c3, upper half-ellipse with half-axes
//! (a_lat,max, r⁺·a_lat,max) for a_p ≥ 0 and lower half with r⁻ for a_p < 0.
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
pub use fit::{fit, objective, FitBounds, FitOptions, FitReport, FitVerdict, Loss, SpeedKind};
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

/// The five envelope parameters {c1, c2, c3, r⁺, r⁻} (envelope JSON of DESIGN.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    pub c1: f64,
    pub c2: f64,
    pub c3: f64,
    pub r_pos: f64,
    pub r_neg: f64,
}

/// What makes an envelope unusable (the first one found, in field order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EnvelopeFault {
    /// The named parameter is not a finite number.
    NotFinite(&'static str),
    /// The named ratio r± is not > 0 (its value).
    NotPositive(&'static str, f64),
    /// Outside the exactness domain of Problem 1's SOCP: c2 < 0 (its value), so a lower
    /// speed at the same kinetic energy would raise a_lat,max(v) = 2c1E + c2v + c3 and the
    /// optimum would gain from E > v²/2: relaxations (5) and (13) would not be exact.
    NotExact(&'static str, f64),
}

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
        ];
        if let Some(&(name, _)) = fields.iter().find(|(_, x)| !x.is_finite()) {
            return Some(EnvelopeFault::NotFinite(name));
        }
        if let Some(f) = fields[3..]
            .iter()
            .find(|(_, x)| *x <= 0.0)
            .map(|&(name, x)| EnvelopeFault::NotPositive(name, x))
        {
            return Some(f);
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

    /// Largest propulsive acceleration available at (v, a_lat): r⁺·a_max·√(1 − (a_lat/a_max)²),
    /// 0 when |a_lat| ≥ a_max.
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
        let q = a_lat / amax;
        amax * (1.0 - q * q).max(0.0).sqrt()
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
    }
}
