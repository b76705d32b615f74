//! The car identified from its own log: the simple power unit (paper eq. 40) and the
//! resistances, per unit mass, by least squares on the samples where the car's
//! longitudinal acceleration is known physics —
//!
//! - full throttle (held at least [`IdentifyOptions::hold_s`] on both sides):
//!   a + g·sin θ = p/v − d·v² − c_roll·g·cos θ, with p = P/m the power at the wheels per
//!   mass and d = c_d0/m;
//! - coasting (off both pedals, held likewise): a + g·sin θ = −d·v² − c_roll·g·cos θ.
//!
//! Rows more than [`IdentifyOptions::trim_sigma`] robust standard deviations off the fit
//! are trimmed, the fit repeated until no row leaves (gear shifts, traction-limited
//! launches, pedal and acceleration out of step). Braking needs no model: the envelope
//! bounds it. A coasting car in gear also brakes on its engine, which the simple power
//! unit (P_min = 0) does not have: when the fitted rolling resistance leaves the
//! plausible [0, [`IdentifyOptions::max_roll_coeff`]], the coasting rows are left out and
//! c_roll is the stated default, and the report says so.
//!
//! Within physics: the drag per mass must lie in [`DRAG_MIN_1PM`, `DRAG_MAX_1PM`] (½ρ·CdA/m
//! of real cars) and be determined by the samples (standard error at most half of it);
//! otherwise the lap cannot separate power from drag and the drag is the stated
//! [`DRAG_PRIOR_1PM`], power refitted. Every parameter carries its standard error. A car
//! whose top speed at full power lies outside [`TOP_SPEED_RANGE`] of the log's measured
//! top speed is refused (exit 1): it cannot be the car that drove the laps.
//!
//! Lap times depend only on p, d and c_roll (every force of the optimal-control problems
//! scales with the mass), so the mass written is the one given or [`DEFAULT_MASS_KG`]; the
//! written car has c_s = 1 (p is already at the wheels), c_d1 = 0 and P_min = 0.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::{Vehicle, G};
use crate::error::{Error, Result};
use crate::numeric::stats::{gram_inverse_diag, least_squares, median};

/// The mass written when none is given [kg]. Lap times do not depend on it.
pub const DEFAULT_MASS_KG: f64 = 1000.0;

/// The physical range of the drag per mass d = ½ρ·CdA/m [1/m]: CdA/m from 8e-5 m²/kg (a
/// streamlined record car) to 5e-3 m²/kg (a light car with a parachute's drag), ρ = 1.2.
pub const DRAG_MIN_1PM: f64 = 5e-5;
pub const DRAG_MAX_1PM: f64 = 3e-3;
/// The prior when the lap does not determine the drag: CdA/m = 6.5e-4 m²/kg (0.85 m²
/// over 1300 kg, a GT or a road car; an F1 car is about 1.6e-3).
pub const DRAG_PRIOR_1PM: f64 = 0.6 * 6.5e-4;
/// The drag is determined when its standard error is at most this share of it.
pub const DRAG_MAX_REL_SE: f64 = 0.5;
/// An identified car whose top speed at full power is outside this range of the lap's
/// measured top speed is refused: it cannot be the car that drove the lap.
pub const TOP_SPEED_RANGE: (f64, f64) = (0.9, 2.0);

/// Fewest full-throttle rows that identify the power.
pub const MIN_FULL_THROTTLE_ROWS: usize = 40;

/// Settings of the identification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentifyOptions {
    /// The car's mass [kg]; `None`: [`DEFAULT_MASS_KG`].
    pub mass_kg: Option<f64>,
    /// Only samples faster than this [m/s].
    pub min_speed_mps: f64,
    /// A pedal state counts when held this long before and after the sample [s].
    pub hold_s: f64,
    /// Coasting: throttle at most this fraction of full throttle ...
    pub coast_throttle: f64,
    /// ... and brake at most this fraction.
    pub coast_brake: f64,
    /// Trim rows farther than this many robust standard deviations from the fit.
    pub trim_sigma: f64,
    /// Largest plausible rolling-resistance coefficient.
    pub max_roll_coeff: f64,
    /// c_roll used when coasting does not identify it.
    pub default_roll_coeff: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            mass_kg: None,
            min_speed_mps: 15.0,
            hold_s: 0.3,
            coast_throttle: 0.03,
            coast_brake: 0.03,
            trim_sigma: 3.0,
            max_roll_coeff: 0.03,
            default_roll_coeff: 0.015,
        }
    }
}

/// One stretch of samples (a lap), every slice of one length.
#[derive(Debug, Clone, Copy)]
pub struct IdentifyInput<'a> {
    /// Time [s], non-decreasing.
    pub t: &'a [f64],
    pub v: &'a [f64],
    /// Longitudinal acceleration (dv/dt, or an accelerometer that matches it) [m/s²].
    pub a_long: &'a [f64],
    pub throttle: &'a [f64],
    /// Brake (fraction), when logged: without it coasting cannot be told from braking.
    pub brake: Option<&'a [f64]>,
    pub slope: Option<&'a [f64]>,
    /// The calibrated full-throttle reading.
    pub full_throttle: f64,
    /// At full throttle from this reading up.
    pub full_throttle_limit: f64,
}

/// One group of rows and how it fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowGroup {
    /// Samples that qualified.
    pub samples: usize,
    /// Kept after trimming (the fit's rows).
    pub used: usize,
    /// Speed range of the rows used [m/s].
    pub v_min_mps: f64,
    pub v_max_mps: f64,
    /// RMS and mean of the residuals of the rows used [m/s²].
    pub residual_rms_mps2: f64,
    pub residual_mean_mps2: f64,
}

/// The identified car.
#[derive(Debug, Clone, Serialize)]
pub struct Identified {
    /// The vehicle (simple power unit) as written.
    pub vehicle: Vehicle,
    /// Power at the wheels per mass p = P/m [W/kg].
    pub power_per_mass_wpkg: f64,
    /// Aerodynamic drag per mass d = c_d0/m [1/m].
    pub drag_per_mass_1pm: f64,
    /// Rolling-resistance coefficient.
    pub roll_coeff: f64,
    /// Standard errors of p, d and c_roll from the fit's residuals (0 for a value fixed
    /// at its default or prior; `None` when the rows do not give one).
    pub power_per_mass_se: Option<f64>,
    pub drag_per_mass_se: Option<f64>,
    pub roll_coeff_se: Option<f64>,
    /// Whether the drag came from the data or is the stated prior (and why), in words.
    pub drag_source: String,
    /// The largest speed of the samples the car was identified from [m/s].
    pub measured_top_speed_mps: f64,
    /// Whether c_roll came from the data or is the default (and why), in words.
    pub roll_source: String,
    pub mass_kg: f64,
    /// "given", or the default and why it does not matter.
    pub mass_source: String,
    pub full_throttle: RowGroup,
    pub coasting: RowGroup,
    /// Top speed of the identified car on the flat, p/v = d·v² + c_roll·g [m/s].
    pub top_speed_mps: f64,
    pub notes: Vec<String>,
}

/// Whether every sample within ±`hold` of sample i satisfies `ok`.
fn held(t: &[f64], i: usize, hold: f64, ok: &dyn Fn(usize) -> bool) -> bool {
    let n = t.len();
    if t[i] - t[0] < hold || t[n - 1] - t[i] < hold {
        return false;
    }
    let lo = t.partition_point(|x| *x < t[i] - hold);
    let hi = t.partition_point(|x| *x <= t[i] + hold);
    (lo..hi).all(ok)
}

/// One row of the least squares: basis (1/v or 0, −v², −g·cos θ), target a + g·sin θ.
struct Row {
    basis: [f64; 3],
    y: f64,
    v: f64,
    full: bool,
}

fn rows(inputs: &[IdentifyInput], opts: &IdentifyOptions) -> Vec<Row> {
    let mut out = Vec::new();
    for inp in inputs {
        let n = inp.t.len();
        for i in 0..n {
            let v = inp.v[i];
            if v.is_nan() || v <= opts.min_speed_mps || !inp.a_long[i].is_finite() {
                continue;
            }
            let full = |j: usize| inp.throttle[j] >= inp.full_throttle_limit;
            let coast = |j: usize| {
                inp.throttle[j] <= opts.coast_throttle * inp.full_throttle
                    && inp.brake.is_some_and(|b| b[j] <= opts.coast_brake)
            };
            let is_full = held(inp.t, i, opts.hold_s, &full);
            if !is_full && !held(inp.t, i, opts.hold_s, &coast) {
                continue;
            }
            let th = inp.slope.map_or(0.0, |s| s[i]);
            out.push(Row {
                basis: [if is_full { 1.0 / v } else { 0.0 }, -v * v, -G * th.cos()],
                y: inp.a_long[i] + G * th.sin(),
                v,
                full: is_full,
            });
        }
    }
    out
}

/// (p, d, c_roll), the rows kept, and each parameter's standard error.
type TrimmedFit = ([f64; 3], Vec<bool>, [Option<f64>; 3]);

/// Least squares over the `eligible` rows, each `fixed` parameter moved to the target,
/// trimmed (each group of rows against its own robust spread; a trimmed row may come
/// back) until no row changes. Returns (p, d, c_roll), the rows used and the standard
/// error of each parameter (0 for a fixed one; `None` when the rows do not give one).
fn trimmed_fit(
    rows: &[Row],
    eligible: &[bool],
    fixed: [Option<f64>; 3],
    trim: f64,
) -> Option<TrimmedFit> {
    let mut keep = eligible.to_vec();
    let mut x = [0.0; 3];
    let free: Vec<usize> = (0..3).filter(|&k| fixed[k].is_none()).collect();
    let design = |keep: &[bool]| -> (Vec<Vec<f64>>, Vec<f64>) {
        (0..rows.len())
            .filter(|&i| keep[i])
            .map(|i| {
                let r = &rows[i];
                let y = r.y
                    - (0..3)
                        .filter_map(|k| fixed[k].map(|c| c * r.basis[k]))
                        .sum::<f64>();
                (free.iter().map(|&k| r.basis[k]).collect(), y)
            })
            .unzip()
    };
    // The design of the rows kept, while it still matches `keep`.
    let mut last: Option<Vec<Vec<f64>>> = None;
    for _ in 0..30 {
        let (a, b) = design(&keep);
        let sol = least_squares(&a, &b, None)?;
        last = Some(a);
        for k in 0..3 {
            x[k] = fixed[k].unwrap_or(0.0);
        }
        for (j, &k) in free.iter().enumerate() {
            x[k] = sol[j];
        }
        let mut changed = false;
        for full in [true, false] {
            let members: Vec<usize> = (0..rows.len())
                .filter(|&i| eligible[i] && rows[i].full == full)
                .collect();
            let kept_res = members
                .iter()
                .filter(|&&i| keep[i])
                .map(|&i| residual(&rows[i], &x));
            let Some(med) = median(kept_res.clone()) else {
                continue;
            };
            let mad = median(kept_res.map(|r| (r - med).abs())).unwrap_or(0.0);
            let sigma = (1.4826 * mad).max(1e-3);
            for &i in &members {
                let k = (residual(&rows[i], &x) - med).abs() <= trim * sigma;
                if k != keep[i] {
                    keep[i] = k;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
        last = None;
    }
    // Standard errors: σ²·(AᵀA)⁻¹ of the rows used.
    let a = last.unwrap_or_else(|| design(&keep).0);
    let used: Vec<usize> = (0..rows.len()).filter(|&i| keep[i]).collect();
    let dof = used.len().saturating_sub(free.len()).max(1) as f64;
    let s2 = used
        .iter()
        .map(|&i| residual(&rows[i], &x).powi(2))
        .sum::<f64>()
        / dof;
    let inv = gram_inverse_diag(&a);
    let mut se = [Some(0.0); 3];
    for (j, &k) in free.iter().enumerate() {
        se[k] = inv.as_ref().map(|d| (s2 * d[j]).sqrt());
    }
    Some((x, keep, se))
}

fn residual(r: &Row, x: &[f64; 3]) -> f64 {
    r.y - (r.basis[0] * x[0] + r.basis[1] * x[1] + r.basis[2] * x[2])
}

fn group(rows: &[Row], keep: &[bool], x: &[f64; 3], full: bool) -> RowGroup {
    let members: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].full == full).collect();
    let used: Vec<usize> = members.iter().copied().filter(|&i| keep[i]).collect();
    let res: Vec<f64> = used.iter().map(|&i| residual(&rows[i], x)).collect();
    let n = res.len().max(1) as f64;
    RowGroup {
        samples: members.len(),
        used: used.len(),
        v_min_mps: used
            .iter()
            .map(|&i| rows[i].v)
            .fold(f64::INFINITY, f64::min),
        v_max_mps: used.iter().map(|&i| rows[i].v).fold(0.0, f64::max),
        residual_rms_mps2: (res.iter().map(|r| r * r).sum::<f64>() / n).sqrt(),
        residual_mean_mps2: res.iter().sum::<f64>() / n,
    }
}

/// Identifies the car from `inputs` (`name` names it; `source` names the log in errors).
pub fn identify(
    inputs: &[IdentifyInput],
    opts: &IdentifyOptions,
    name: &str,
    source: &Path,
) -> Result<Identified> {
    if let Some(m) = opts.mass_kg {
        if !(m.is_finite() && m > 0.0) {
            return Err(Error::Usage(format!("--mass must be > 0 kg, got {m}")));
        }
    }
    let rows = rows(inputs, opts);
    let n_full = rows.iter().filter(|r| r.full).count();
    if n_full < MIN_FULL_THROTTLE_ROWS {
        return Err(Error::input(
            source,
            "throttle",
            format!(
                "{n_full} samples held at full throttle above {} m/s; the power needs at least {MIN_FULL_THROTTLE_ROWS}",
                opts.min_speed_mps
            ),
        ));
    }
    let n_coast = rows.len() - n_full;
    let unfit = || {
        Error::input(
            source,
            "speed",
            "the full-throttle and coasting samples do not determine power and drag (too narrow a speed range)",
        )
    };
    let mut notes = Vec::new();
    let all = vec![true; rows.len()];
    // Free rolling resistance first; its plausibility decides whether coasting stays.
    let free = if n_coast >= MIN_FULL_THROTTLE_ROWS / 2 {
        trimmed_fit(&rows, &all, [None; 3], opts.trim_sigma)
    } else {
        None
    };
    let full_only: Vec<bool> = rows.iter().map(|r| r.full).collect();
    let (x, keep, se, roll_source, eligible) = match free {
        Some((x, keep, se)) if (0.0..=opts.max_roll_coeff).contains(&x[2]) => (
            x,
            keep,
            se,
            "identified from the coasting samples".to_string(),
            all.clone(),
        ),
        free => {
            let fixed = opts.default_roll_coeff;
            let (x, keep, se) = trimmed_fit(
                &rows,
                &full_only,
                [None, None, Some(fixed)],
                opts.trim_sigma,
            )
            .ok_or_else(unfit)?;
            let why = match free {
                Some((xf, _, _)) => {
                    // What coasting shows beyond drag and the default rolling resistance.
                    let coast: Vec<f64> = rows
                        .iter()
                        .filter(|r| !r.full)
                        .map(|r| residual(r, &x))
                        .collect();
                    let extra = -median(coast.iter().copied()).unwrap_or(0.0);
                    format!(
                        "coasting fits only with c_roll = {:.3}, outside the plausible 0..{}: off the throttle the car decelerates {extra:.2} m/s² (median of {} samples) more than drag and c_roll = {fixed} explain — engine braking in gear",
                        xf[2],
                        opts.max_roll_coeff,
                        coast.len()
                    )
                }
                None if inputs.iter().all(|i| i.brake.is_none()) => {
                    "no brake signal: coasting cannot be told from braking".to_string()
                }
                None => format!("{n_coast} coasting samples are too few"),
            };
            notes.push(format!(
                "rolling resistance fixed at the default c_roll = {fixed}: {why}; power and drag from the full-throttle samples alone"
            ));
            (
                x,
                keep,
                se,
                format!("default {fixed}: {why}"),
                full_only.clone(),
            )
        }
    };
    // Drag within physics: d = ½ρ·CdA/m between [`DRAG_MIN_1PM`] and [`DRAG_MAX_1PM`],
    // and determined by the lap (standard error at most half of it). Otherwise the lap
    // cannot separate power from drag (a narrow speed range at full throttle, power that
    // varies with the gear): the stated prior, and power (and c_roll) refitted.
    let (mut x, mut keep, mut se) = (x, keep, se);
    let mut drag_source = "identified from the full-throttle samples".to_string();
    let (d_free, d_se) = (x[1], se[1]);
    let determined = d_se.is_some_and(|e| e <= DRAG_MAX_REL_SE * d_free.abs());
    if !(d_free.is_finite() && (DRAG_MIN_1PM..=DRAG_MAX_1PM).contains(&d_free) && determined) {
        let fixed = [
            None,
            Some(DRAG_PRIOR_1PM),
            (eligible == full_only).then_some(x[2]),
        ];
        if let Some((xp, kp, sp)) = trimmed_fit(&rows, &eligible, fixed, opts.trim_sigma) {
            let why = if !(DRAG_MIN_1PM..=DRAG_MAX_1PM).contains(&d_free) {
                format!(
                    "the fit gives c_d0/m = {d_free:.3e} 1/m, outside the physical {DRAG_MIN_1PM:.0e}..{DRAG_MAX_1PM:.0e} (½ρ·CdA/m)"
                )
            } else {
                format!(
                    "the lap does not separate power from drag (c_d0/m = {d_free:.3e} ± {:.1e} 1/m)",
                    d_se.unwrap_or(f64::NAN)
                )
            };
            notes.push(format!(
                "drag per mass set to the stated prior c_d0/m = {DRAG_PRIOR_1PM:.1e} 1/m (½ρ·CdA/m with CdA/m = 6.5e-4 m²/kg, a GT or road car): {why}; power refitted"
            ));
            drag_source = format!("prior {DRAG_PRIOR_1PM:.1e}: {why}");
            (x, keep, se) = (xp, kp, sp);
        }
    }
    let (p, d, c_roll) = (x[0], x[1], x[2]);
    if !(p.is_finite() && p > 0.0) {
        return Err(Error::input(
            source,
            "throttle",
            format!("the full-throttle samples give a power per mass of {p:.1} W/kg: not a power-limited car"),
        ));
    }
    if !(d.is_finite() && d >= 0.0) {
        return Err(Error::input(
            source,
            "speed",
            format!(
                "the full-throttle samples give a negative drag (c_d0/m = {d:.3e} 1/m): the acceleration does not fall with speed as drag predicts"
            ),
        ));
    }
    let (mass, mass_source) = match opts.mass_kg {
        Some(m) => (m, "given".to_string()),
        None => (
            DEFAULT_MASS_KG,
            format!(
                "the stated default {DEFAULT_MASS_KG} kg: lap times depend only on the per-mass values P/m, c_d0/m and c_roll"
            ),
        ),
    };
    let text = vehicle_toml_text(name, mass, p, d, c_roll, &[]);
    let vehicle = Vehicle::parse(&text, Path::new("<identified vehicle>"))?;
    // Top speed: p/v = d v² + c_roll g, by bisection on the flat.
    let (mut lo, mut hi) = (1.0, 400.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if p / mid > d * mid * mid + c_roll * G {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // The car that drove the lap reaches its measured top speed at most at full power.
    let measured_top = inputs
        .iter()
        .flat_map(|i| i.v.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let (lo_k, hi_k) = TOP_SPEED_RANGE;
    if measured_top > 0.0 && !(lo_k * measured_top..=hi_k * measured_top).contains(&lo) {
        return Err(Error::Check(format!(
            "{}: the identified car (P/m = {p:.1} W/kg, c_d0/m = {d:.3e} 1/m, c_roll = {c_roll:.4}) would reach {lo:.1} m/s at full power, {:.2}× the lap's measured top speed of {measured_top:.1} m/s (plausible {lo_k}×..{hi_k}×): it cannot be this car; give a vehicle file (--vehicle)",
            source.display(),
            lo / measured_top
        )));
    }
    Ok(Identified {
        vehicle,
        power_per_mass_wpkg: p,
        power_per_mass_se: se[0],
        drag_per_mass_se: se[1],
        roll_coeff_se: se[2],
        drag_source,
        measured_top_speed_mps: measured_top,
        drag_per_mass_1pm: d,
        roll_coeff: c_roll,
        roll_source,
        mass_kg: mass,
        mass_source,
        full_throttle: group(&rows, &keep, &x, true),
        coasting: group(&rows, &keep, &x, false),
        top_speed_mps: lo,
        notes,
    })
}

/// The vehicle TOML of a simple power unit (the format of
/// `fixtures/vehicles/simple-gt.toml`), `comments` written as `#` lines on top.
fn vehicle_toml_text(
    name: &str,
    mass: f64,
    p: f64,
    d: f64,
    c_roll: f64,
    comments: &[String],
) -> String {
    let mut s = String::new();
    for c in comments {
        let _ = writeln!(s, "# {c}");
    }
    let _ = writeln!(s, "name = {}", toml_string(name));
    let _ = writeln!(s, "\n[chassis]");
    let _ = writeln!(s, "mass_kg = {mass:?}");
    let _ = writeln!(s, "drag_c0_ns2pm2 = {:?}", d * mass);
    let _ = writeln!(s, "drag_c1_ns2pm = 0.0");
    let _ = writeln!(s, "roll_coeff = {c_roll:?}");
    let _ = writeln!(
        s,
        "wheel_slip_coeff = 1.0   # the power below is already at the wheels"
    );
    let _ = writeln!(s, "\n[powertrain]");
    let _ = writeln!(s, "kind = \"simple\"");
    let _ = writeln!(s, "power_max_w = {:?}", p * mass);
    let _ = writeln!(s, "power_min_w = 0.0        # braking is the envelope's");
    s
}

fn toml_string(s: &str) -> String {
    let escaped: String = s
        .chars()
        .flat_map(|c| match c {
            '"' => vec!['\\', '"'],
            '\\' => vec!['\\', '\\'],
            c if c.is_control() => vec![' '],
            c => vec![c],
        })
        .collect();
    format!("\"{escaped}\"")
}

impl Identified {
    /// The vehicle TOML with the identification on top as comments: the per-mass
    /// values, the samples used and the residuals.
    pub fn to_toml(&self, log: &Path) -> String {
        let g = |name: &str, r: &RowGroup| {
            if r.used == 0 {
                return format!("{name}: {} samples, none used", r.samples);
            }
            format!(
                "{name}: {} samples, {} used after trimming, {:.1}–{:.1} m/s, residual RMS {:.3} m/s² (mean {:+.3})",
                r.samples, r.used, r.v_min_mps, r.v_max_mps, r.residual_rms_mps2, r.residual_mean_mps2
            )
        };
        let mut c = vec![
            format!("Identified by lapmcap from {}.", log.display()),
            format!(
                "Per mass: P/m = {:.2} W/kg at the wheels, c_d0/m = {:.4e} 1/m, c_roll = {:.4} ({}).",
                self.power_per_mass_wpkg, self.drag_per_mass_1pm, self.roll_coeff, self.roll_source
            ),
            format!("Mass: {} kg, {}.", self.mass_kg, self.mass_source),
            g("Full throttle", &self.full_throttle),
            g("Coasting", &self.coasting),
            format!("Top speed on the flat: {:.1} m/s.", self.top_speed_mps),
        ];
        c.extend(self.notes.iter().cloned());
        vehicle_toml_text(
            &self.vehicle.name,
            self.mass_kg,
            self.power_per_mass_wpkg,
            self.drag_per_mass_1pm,
            self.roll_coeff,
            &c,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of a stretch at 20 Hz (times, speed, acceleration, throttle, brake).
    struct Stretch {
        t: Vec<f64>,
        v: Vec<f64>,
        a: Vec<f64>,
        throttle: Vec<f64>,
        brake: Vec<f64>,
    }

    /// Full throttle accelerating from 20 m/s for 90 s, then coasting (optionally with
    /// engine braking): exact physics of the per-mass model.
    fn stretch(p: f64, d: f64, c: f64, engine_brake: f64) -> Stretch {
        let mut s = Stretch {
            t: vec![],
            v: vec![],
            a: vec![],
            throttle: vec![],
            brake: vec![],
        };
        let dt = 0.05;
        let mut vel: f64 = 20.0;
        for i in 0..3000 {
            let full = i < 1800;
            let acc = if full {
                p / vel - d * vel * vel - c * G
            } else {
                -d * vel * vel - c * G - engine_brake
            };
            s.t.push(i as f64 * dt);
            s.v.push(vel);
            s.a.push(acc);
            s.throttle.push(if full { 0.985 } else { 0.0 });
            s.brake.push(0.0);
            vel += acc * dt;
        }
        s
    }

    fn run(s: &Stretch, mass_kg: Option<f64>) -> Result<Identified> {
        let inp = IdentifyInput {
            t: &s.t,
            v: &s.v,
            a_long: &s.a,
            throttle: &s.throttle,
            brake: Some(&s.brake),
            slope: None,
            full_throttle: 0.985,
            full_throttle_limit: 0.955,
        };
        let opts = IdentifyOptions {
            mass_kg,
            ..IdentifyOptions::default()
        };
        identify(&[inp], &opts, "t", Path::new("x.mcap"))
    }

    #[test]
    fn exact_samples_give_back_the_car() {
        let s = stretch(300.0, 3.5e-4, 0.012, 0.0);
        let id = run(&s, None).unwrap();
        assert!(
            (id.power_per_mass_wpkg / 300.0 - 1.0).abs() < 1e-6,
            "{id:?}"
        );
        assert!((id.drag_per_mass_1pm / 3.5e-4 - 1.0).abs() < 1e-6);
        assert!((id.roll_coeff - 0.012).abs() < 1e-6);
        assert_eq!(id.mass_kg, DEFAULT_MASS_KG);
        assert!((id.vehicle.peak_power_w() - 300.0 * DEFAULT_MASS_KG).abs() < 1e-6);
        let toml = id.to_toml(Path::new("log.mcap"));
        let back = Vehicle::parse(&toml, Path::new("back.toml")).unwrap();
        assert_eq!(back, id.vehicle);
        let heavy = run(&s, Some(1500.0)).unwrap();
        assert_eq!(heavy.vehicle.chassis.mass_kg, 1500.0);
        assert!((heavy.vehicle.chassis.drag_c0_ns2pm2 / 1500.0 - 3.5e-4).abs() < 1e-9);
        assert!(run(&s, Some(-1.0)).is_err());
    }

    #[test]
    fn engine_braking_leaves_the_rolling_resistance_at_its_default() {
        let id = run(&stretch(300.0, 3.5e-4, 0.012, 1.5), None).unwrap();
        assert_eq!(id.roll_coeff, 0.015);
        assert!(
            id.roll_source.contains("engine braking"),
            "{}",
            id.roll_source
        );
        // The power and drag still describe the full-throttle rows.
        assert!(
            id.full_throttle.residual_rms_mps2 < 0.05,
            "{:?}",
            id.full_throttle
        );
        assert!((id.power_per_mass_wpkg / 300.0 - 1.0).abs() < 0.05);
    }

    #[test]
    fn too_little_full_throttle_is_an_error_naming_the_field() {
        let mut s = stretch(300.0, 3.5e-4, 0.012, 0.0);
        s.throttle.iter_mut().for_each(|th| *th = 0.5);
        let e = run(&s, None).unwrap_err().to_string();
        assert!(e.starts_with("x.mcap: throttle:"), "{e}");
    }

    #[test]
    fn a_drag_outside_physics_falls_back_to_the_stated_prior() {
        // Power that rises with speed (a gearbox, rpm climbing in each gear): the fit's
        // drag comes out negative, which no car has.
        let mut s = stretch(300.0, 3.5e-4, 0.012, 0.0);
        let mut vel: f64 = 20.0;
        for c in [&mut s.t, &mut s.v, &mut s.a, &mut s.throttle, &mut s.brake] {
            c.truncate(1000);
        }
        for i in 0..1000 {
            s.throttle[i] = if i < 400 { 0.985 } else { 0.0 };
            let acc = if i < 400 {
                (200.0 + 1.0 * vel) / vel - 1e-5 * vel * vel - 0.012 * G
            } else {
                -1e-5 * vel * vel - 0.012 * G
            };
            s.v[i] = vel;
            s.a[i] = acc;
            vel += acc * 0.05;
        }
        let id = run(&s, None).unwrap();
        assert_eq!(id.drag_per_mass_1pm, DRAG_PRIOR_1PM, "{id:?}");
        assert!(id.drag_source.starts_with("prior"), "{}", id.drag_source);
        assert_eq!(id.drag_per_mass_se, Some(0.0));
        assert!(id.power_per_mass_se.is_some_and(|e| e > 0.0));
        assert!(id.notes.iter().any(|n| n.contains("stated prior")));
    }

    #[test]
    fn a_car_far_faster_than_its_lap_is_refused() {
        // Ten seconds of full throttle on a car with little drag: it would reach 2.2 times
        // the speed it was logged at.
        let mut s = stretch(300.0, 6e-5, 0.012, 0.0);
        for c in [&mut s.t, &mut s.v, &mut s.a, &mut s.throttle, &mut s.brake] {
            c.truncate(200);
        }
        let e = run(&s, None).unwrap_err();
        assert!(matches!(e, Error::Check(_)), "{e}");
        let e = e.to_string();
        assert!(
            e.contains("top speed") && e.contains("cannot be this car"),
            "{e}"
        );
    }
}
