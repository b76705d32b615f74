//! Which g-g envelope a study uses and where it came from: a Problem 2 fit of the lap's
//! grip-limited samples or an envelope read from a file, then scaled by a given κ or by
//! the κ that best matches the samples (paper eq. 65); and the check of the envelope
//! used against those samples, band by band.

use serde::Serialize;

use super::check::{check_envelope, CheckOptions, EnvelopeCheck};
use super::{fit, fit_kappa, Envelope, FitOptions, FitReport, GlPoint, KappaOptions, KappaReport};
use crate::error::{Error, Result};

/// What the user asked for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnvelopeRequest {
    /// How to fit, when no envelope is given.
    pub fit: FitOptions,
    /// Use this envelope (and name its source, e.g. the file) instead of fitting one.
    pub given: Option<(Envelope, String)>,
    /// Scale the grip by κ (c1, c2, c3 times κ).
    pub kappa: Option<f64>,
    /// Find the κ that best matches the grip-limited samples and apply it.
    pub identify_kappa: bool,
}

/// The envelope a study uses.
#[derive(Debug, Clone, Serialize)]
pub struct EnvelopeChoice {
    /// The envelope used downstream (after any κ scaling).
    pub envelope: Envelope,
    /// "fit" (Problem 2 on the lap's grip-limited samples) or the file it was read from.
    pub source: String,
    /// The κ applied (paper eq. 65).
    pub kappa: f64,
    /// The fit's report, when the envelope was fitted.
    pub fit: Option<FitReport>,
    /// The κ identification, when asked for.
    pub kappa_fit: Option<KappaReport>,
    /// The envelope used against the grip-limited samples, band by band.
    pub check: EnvelopeCheck,
}

/// Picks the envelope for the grip-limited samples `gl` as `req` asks.
pub fn choose_envelope(gl: &[GlPoint], req: &EnvelopeRequest) -> Result<EnvelopeChoice> {
    if let Some(k) = req.kappa {
        if !(k.is_finite() && k > 0.0) {
            return Err(Error::Usage(format!("--kappa must be > 0, got {k}")));
        }
        if req.identify_kappa {
            return Err(Error::Usage(
                "--kappa and --identify-kappa exclude each other".into(),
            ));
        }
    }
    let (base, source, fit_report) = match &req.given {
        Some((e, src)) => (*e, src.clone(), None),
        None => {
            let r = fit(gl, &req.fit)?;
            (r.envelope, "fit".to_string(), Some(r))
        }
    };
    if req.identify_kappa {
        let kr = fit_kappa(&base, gl, &KappaOptions::default())?;
        let envelope = base.scaled(kr.kappa);
        return Ok(EnvelopeChoice {
            envelope,
            source,
            kappa: kr.kappa,
            fit: fit_report,
            kappa_fit: Some(kr),
            check: check_envelope(&envelope, gl, &CheckOptions::default()),
        });
    }
    let k = req.kappa.unwrap_or(1.0);
    let envelope = base.scaled(k);
    Ok(EnvelopeChoice {
        envelope,
        source,
        kappa: k,
        fit: fit_report,
        kappa_fit: None,
        check: check_envelope(&envelope, gl, &CheckOptions::default()),
    })
}
