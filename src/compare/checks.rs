//! The checks `compare` gates on: per problem, limits on |T_opt − T_measured| (seconds
//! and percent), on the RMS and the largest |Δv|, and the tolerances of a baseline
//! comparison; read from a versioned `checks.toml` (so a CI configuration lives in the
//! repository it gates) and/or given as flags. Evaluated per lap into [`CheckOutcome`]s.
//!
//! ```toml
//! version = 1
//! [p1]
//! max_lap_time_delta_s = 3.0
//! max_lap_time_delta_pct = 4.0
//! max_dv_rms_mps = 3.0
//! max_dv_abs_mps = 12.0
//! [p3]
//! max_lap_time_delta_s = 0.5
//! [baseline]
//! lap_time_s = 0.01
//! envelope_pct = 0.5
//! segment_time_s = 0.01
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::study::{Delta, Study};

/// The version of the checks file this build reads.
pub const CHECKS_VERSION: u32 = 1;

/// Limits on one problem's optimum against the measured lap (`None`: not checked).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// |T_opt − T_measured| [s] (Euler lap times on the shared grid).
    pub max_lap_time_delta_s: Option<f64>,
    /// 100·|T_opt − T_measured| / T_measured [%].
    pub max_lap_time_delta_pct: Option<f64>,
    /// RMS of Δv = v_opt − v_measured over the nodes [m/s].
    pub max_dv_rms_mps: Option<f64>,
    /// Largest |Δv| [m/s].
    pub max_dv_abs_mps: Option<f64>,
}

impl Limits {
    /// `other`'s limits where it sets one, else these.
    pub fn overridden_by(&self, other: &Limits) -> Limits {
        Limits {
            max_lap_time_delta_s: other.max_lap_time_delta_s.or(self.max_lap_time_delta_s),
            max_lap_time_delta_pct: other.max_lap_time_delta_pct.or(self.max_lap_time_delta_pct),
            max_dv_rms_mps: other.max_dv_rms_mps.or(self.max_dv_rms_mps),
            max_dv_abs_mps: other.max_dv_abs_mps.or(self.max_dv_abs_mps),
        }
    }

    fn any(&self) -> bool {
        self.max_lap_time_delta_s.is_some()
            || self.max_lap_time_delta_pct.is_some()
            || self.max_dv_rms_mps.is_some()
            || self.max_dv_abs_mps.is_some()
    }
}

/// Tolerances of a comparison against a baseline summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineTolerances {
    /// |ΔT| of each optimal lap time [s].
    pub lap_time_s: f64,
    /// Largest relative change of an envelope parameter [%].
    pub envelope_pct: f64,
    /// |ΔT| of the Problem 1 time of any segment [s].
    pub segment_time_s: f64,
}

impl Default for BaselineTolerances {
    fn default() -> Self {
        BaselineTolerances {
            lap_time_s: 0.01,
            envelope_pct: 0.5,
            segment_time_s: 0.01,
        }
    }
}

/// Everything `compare` checks.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Checks {
    pub p1: Limits,
    pub p3: Limits,
    pub baseline: BaselineTolerances,
    /// The checks file, when one was read.
    pub file: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ChecksFile {
    version: u32,
    #[serde(default)]
    p1: Limits,
    #[serde(default)]
    p3: Limits,
    #[serde(default)]
    baseline: Option<BaselineTolerances>,
}

impl Checks {
    /// Reads a checks TOML file (see the module doc); refuses another version.
    pub fn read(path: &Path) -> Result<Checks> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let f: ChecksFile =
            toml::from_str(&text).map_err(|e| Error::input(path, "checks", e.message()))?;
        if f.version != CHECKS_VERSION {
            return Err(Error::input(
                path,
                "version",
                format!(
                    "checks file version {} is not the version {CHECKS_VERSION} this lapmcap reads",
                    f.version
                ),
            ));
        }
        let c = Checks {
            p1: f.p1,
            p3: f.p3,
            baseline: f.baseline.unwrap_or_default(),
            file: Some(path.display().to_string()),
        };
        c.validate().map_err(|m| Error::input(path, "checks", m))?;
        Ok(c)
    }

    /// Every limit and tolerance is finite and ≥ 0.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let b = &self.baseline;
        let mut all = vec![
            ("baseline.lap_time_s", Some(b.lap_time_s)),
            ("baseline.envelope_pct", Some(b.envelope_pct)),
            ("baseline.segment_time_s", Some(b.segment_time_s)),
        ];
        for (p, l) in [("p1", &self.p1), ("p3", &self.p3)] {
            for (n, v) in [
                ("max_lap_time_delta_s", l.max_lap_time_delta_s),
                ("max_lap_time_delta_pct", l.max_lap_time_delta_pct),
                ("max_dv_rms_mps", l.max_dv_rms_mps),
                ("max_dv_abs_mps", l.max_dv_abs_mps),
            ] {
                if let Some(v) = v {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(format!("{p}.{n} = {v} is not a number ≥ 0"));
                    }
                }
            }
        }
        for (n, v) in all.drain(..) {
            if let Some(v) = v {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!("{n} = {v} is not a number ≥ 0"));
                }
            }
        }
        Ok(())
    }

    /// Whether any per-lap limit is set.
    pub fn any_limit(&self) -> bool {
        self.p1.any() || self.p3.any()
    }
}

/// The verdict of one check on one lap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckOutcome {
    /// e.g. "p1.lap_time_delta", "baseline.p1.lap_time".
    pub name: String,
    pub passed: bool,
    /// The measured quantity and its limit, in `unit`.
    pub value: f64,
    pub limit: f64,
    pub unit: String,
    /// What was compared, with the numbers.
    pub detail: String,
}

impl CheckOutcome {
    /// `value ≤ limit`.
    pub fn at_most(
        name: String,
        value: f64,
        limit: f64,
        unit: &str,
        detail: String,
    ) -> CheckOutcome {
        CheckOutcome {
            name,
            passed: value <= limit,
            value,
            limit,
            unit: unit.to_string(),
            detail,
        }
    }
}

/// The per-problem checks of a solved study.
pub fn lap_checks(study: &Study, checks: &Checks) -> Result<Vec<CheckOutcome>> {
    let (Some(opt), Some(d1), Some(d3)) = (&study.optimal, &study.deltas.p1, &study.deltas.p3)
    else {
        return Err(Error::Usage(
            "compare needs the optimal laps: the study was not solved".into(),
        ));
    };
    let tm = study.table.euler_time_s;
    let mut out = Vec::new();
    for (name, limits, t_opt, delta) in [
        ("p1", &checks.p1, opt.p1.lap_time_s, d1),
        ("p3", &checks.p3, opt.p3.lap_time_s, d3),
    ] {
        out.extend(problem_checks(
            name,
            limits,
            t_opt,
            tm,
            delta,
            &study.table.s_m,
        ));
    }
    Ok(out)
}

fn problem_checks(
    p: &str,
    l: &Limits,
    t_opt: f64,
    tm: f64,
    d: &Delta,
    s_m: &[f64],
) -> Vec<CheckOutcome> {
    let dt = t_opt - tm;
    let times = format!(
        "{} {t_opt:.3} s vs measured {tm:.3} s ({dt:+.3} s)",
        p.to_uppercase()
    );
    let mut out = Vec::new();
    if let Some(lim) = l.max_lap_time_delta_s {
        out.push(CheckOutcome::at_most(
            format!("{p}.lap_time_delta"),
            dt.abs(),
            lim,
            "s",
            times.clone(),
        ));
    }
    if let Some(lim) = l.max_lap_time_delta_pct {
        out.push(CheckOutcome::at_most(
            format!("{p}.lap_time_delta_pct"),
            100.0 * dt.abs() / tm,
            lim,
            "%",
            times,
        ));
    }
    if let Some(lim) = l.max_dv_rms_mps {
        let (mean, _, _) = d.dv_stats();
        out.push(CheckOutcome::at_most(
            format!("{p}.dv_rms"),
            d.dv_rms(),
            lim,
            "m/s",
            format!("mean Δv {mean:+.3} m/s over {} nodes", d.dv.len()),
        ));
    }
    if let Some(lim) = l.max_dv_abs_mps {
        let (k, worst) =
            d.dv.iter()
                .enumerate()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .map_or((0, 0.0), |(k, v)| (k, *v));
        out.push(CheckOutcome::at_most(
            format!("{p}.dv_abs"),
            worst.abs(),
            lim,
            "m/s",
            format!(
                "largest Δv {worst:+.3} m/s at s = {:.0} m",
                s_m.get(k).copied().unwrap_or_default()
            ),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_file_is_versioned_and_validated() {
        let dir = std::env::temp_dir().join(format!("lapmcap-checks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.toml");
        std::fs::write(
            &f,
            "version = 1\n[p1]\nmax_lap_time_delta_s = 0.5\n[baseline]\nlap_time_s = 0.2\n",
        )
        .unwrap();
        let c = Checks::read(&f).unwrap();
        assert_eq!(c.p1.max_lap_time_delta_s, Some(0.5));
        assert_eq!(c.p3, Limits::default());
        // Unset baseline keys keep their defaults.
        assert_eq!(c.baseline.lap_time_s, 0.2);
        assert_eq!(
            c.baseline.envelope_pct,
            BaselineTolerances::default().envelope_pct
        );
        std::fs::write(&f, "version = 3\n").unwrap();
        assert!(Checks::read(&f)
            .unwrap_err()
            .to_string()
            .contains("version 3"));
        std::fs::write(&f, "version = 1\n[p3]\nmax_dv_rms_mps = -1\n").unwrap();
        assert!(Checks::read(&f)
            .unwrap_err()
            .to_string()
            .contains("p3.max_dv_rms_mps"));
        std::fs::write(&f, "version = 1\n[p1]\nmax_lap_time = 1\n").unwrap();
        assert!(Checks::read(&f)
            .unwrap_err()
            .to_string()
            .contains("max_lap_time"));
        let flags = Limits {
            max_dv_abs_mps: Some(4.0),
            ..Limits::default()
        };
        let merged = c.p1.overridden_by(&flags);
        assert_eq!(
            (merged.max_lap_time_delta_s, merged.max_dv_abs_mps),
            (Some(0.5), Some(4.0))
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
