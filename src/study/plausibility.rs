//! Plausibility of a study's intermediate results, with the bounds stated here: the
//! grip-limited share of the lap, the fitted envelope, and an optimal lap much slower
//! than the measured one (with its likely causes). The first two are findings that stop
//! `ingest` (exit 1) unless `--accept-warnings`; the last is a warning (it can be the
//! right answer). Also the translation of a fit failure into an error that names the file
//! and the signal to check.

use std::path::Path;

use crate::envelope::Envelope;
use crate::error::Error;
use crate::ingest::{Signal, Telemetry};
use crate::lap::{LapTable, TableOptions};
use crate::ocp::Solution;
use crate::vehicle::{Powertrain, Vehicle};

/// The grip-limited share of the grid's nodes must lie in this range: below it the
/// envelope rests on too little of the lap, above it the throttle cannot be telling full
/// throttle from grip-limited driving (a dead sensor: a mis-scaled one is calibrated to
/// its own full-throttle reading). The upper bound was 90 %, which refused a correctly
/// logged lap: an F1 car on the Hungaroring that lifts and coasts 80 m before braking
/// zones is at full throttle on only 9 % of its nodes (the fidelity benchmark's
/// `Budapest/f1/real` case).
pub const GL_SHARE: (f64, f64) = (0.05, 0.97);
/// a_lat,max over the grip-limited speed range must lie in this range [m/s²] (0.3 g to
/// 7 g).
pub const A_LAT_MAX: (f64, f64) = (3.0, 70.0);
/// a_lat,max at the top of the speed range may not fall below this fraction of its value
/// at the bottom (grip does not fall with speed by more than 20 %).
pub const MIN_GRIP_RATIO: f64 = 0.8;
/// Plausible r⁺ and r⁻.
pub const R_POS: (f64, f64) = (0.05, 2.0);
pub const R_NEG: (f64, f64) = (0.3, 3.0);
/// An optimal lap more than this much slower than the measured one is reported
/// [fraction]: none at all. An optimum is the fastest lap the model allows, so one slower
/// than the car was driven says the model (the car, or the envelope) does not hold the
/// lap. It was 1 %, which let P1 0.4 % slower than a real VBOX lap of an IndyCar pass
/// without a word.
pub const SLOWER_WARN: f64 = 0.0;
/// Problem 3 this much faster than the measured lap is reported [fraction]: it keeps the
/// measured speed on every grip-limited node, so with the right car it lands near the
/// measured lap (within 0.4 % on the real MoTeC laps with the identified car).
pub const P3_FASTER_WARN: f64 = 0.03;

/// Where a signal comes from, for messages ("/vehicle/telemetry:throttle").
fn source(tel: &Telemetry, sig: Signal) -> String {
    tel.resolved
        .iter()
        .find(|r| r.signal == sig)
        .map(|r| format!("{}:{}", r.topic, r.field))
        .or_else(|| {
            tel.derived
                .iter()
                .find(|d| d.signal == sig)
                .map(|_| match sig {
                    Signal::AccelLong => "derived as dv/dt of the speed".to_string(),
                    _ => "derived from the GPS path".to_string(),
                })
        })
        .unwrap_or_else(|| "unmapped".to_string())
}

fn range(x: &[f64]) -> (f64, f64) {
    x.iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        })
}

/// The findings on the lap's grip-limited share (empty when plausible).
pub fn grip_share(table: &LapTable, tel: &Telemetry, opts: &TableOptions) -> Vec<String> {
    let n = table.grip_limited.len().max(1);
    let gl = table.grip_limited.iter().filter(|&&g| g).count();
    let share = gl as f64 / n as f64;
    if (GL_SHARE.0..=GL_SHARE.1).contains(&share) {
        return Vec::new();
    }
    let (lo, hi) = range(&table.throttle);
    vec![format!(
        "{:.0} % of the lap's nodes are grip-limited (throttle < {} above {} m/s), outside \
         the plausible {:.0}–{:.0} %: check the throttle ({}; over the lap it spans \
         {lo:.3}..{hi:.3}, a fraction 0..1 with full throttle near 1 is expected)",
        100.0 * share,
        opts.grip.throttle_threshold,
        opts.grip.min_speed_mps,
        100.0 * GL_SHARE.0,
        100.0 * GL_SHARE.1,
        source(tel, Signal::Throttle)
    )]
}

/// The findings on the envelope over the grip-limited speed range of `table` (empty
/// when plausible).
pub fn envelope(env: &Envelope, table: &LapTable) -> Vec<String> {
    let mut out = Vec::new();
    let (v_lo, v_hi) = range(&table.gl_samples.iter().map(|p| p.v).collect::<Vec<_>>());
    if !(v_lo.is_finite() && v_hi > v_lo) {
        return out;
    }
    let (a_lo, a_hi) = (env.a_lat_max(v_lo), env.a_lat_max(v_hi));
    let peak = (0..=20)
        .map(|k| env.a_lat_max(v_lo + (v_hi - v_lo) * k as f64 / 20.0))
        .fold(f64::NEG_INFINITY, f64::max);
    let least = a_lo.min(a_hi).min(peak);
    if least < A_LAT_MAX.0 || peak > A_LAT_MAX.1 {
        out.push(format!(
            "the fitted lateral grip a_lat,max spans {least:.1}..{peak:.1} m/s² between \
             {v_lo:.0} and {v_hi:.0} m/s, outside the plausible {}..{} m/s²: check accel_lat \
             (its unit and scale) and the curvature",
            A_LAT_MAX.0, A_LAT_MAX.1
        ));
    }
    if a_hi < MIN_GRIP_RATIO * a_lo {
        out.push(format!(
            "the fitted lateral grip falls from {a_lo:.1} m/s² at {v_lo:.0} m/s to {a_hi:.1} \
             m/s² at {v_hi:.0} m/s (c1 = {:.2e}): grip that falls with speed by more than {:.0} % \
             points at a grip-limited set that is not (check the throttle) or at accelerations \
             in the wrong frame",
            env.c1,
            100.0 * (1.0 - MIN_GRIP_RATIO)
        ));
    }
    if !(R_POS.0..=R_POS.1).contains(&env.r_pos) || !(R_NEG.0..=R_NEG.1).contains(&env.r_neg) {
        out.push(format!(
            "the fitted r_pos = {:.3}, r_neg = {:.3} lie outside the plausible {}..{} and \
             {}..{}: check accel_long (its sign and unit) and the vehicle's drag",
            env.r_pos, env.r_neg, R_POS.0, R_POS.1, R_NEG.0, R_NEG.1
        ));
    }
    out
}

/// The warning on an optimal lap (`name`) much slower than the measured one, with the
/// likely causes found in the measured lap: more propulsive work than the vehicle's
/// energy targets allow, more power than the vehicle file gives.
pub fn slower_optimum(
    name: &str,
    sol: &Solution,
    table: &LapTable,
    vehicle: &Vehicle,
) -> Option<String> {
    let measured = table.euler_time_s;
    let excess = sol.lap_time_s - measured;
    if excess <= SLOWER_WARN * measured {
        return None;
    }
    let m = vehicle.chassis.mass_kg;
    let ds = table.ds;
    let work: f64 = table.a_p_mps2.iter().map(|a| (m * a).max(0.0) * ds).sum();
    let power = peak_wheel_power(table, m);
    let mut causes = Vec::new();
    if let (Powertrain::F1Hybrid(p), Some(t)) = (&vehicle.powertrain, &vehicle.targets) {
        let deliverable =
            p.willans_eff * t.fuel_energy_j + p.mguk_deploy_max_j - t.batt_delta_j.max(0.0);
        if work > deliverable {
            causes.push(format!(
                "the measured lap used {:.2} MJ of propulsive work at the wheels, more than \
                 the {:.2} MJ the targets allow (fuel {:.2} MJ at η {:.2}, MGU-K deploy {:.2} MJ)",
                work * 1e-6,
                deliverable * 1e-6,
                t.fuel_energy_j * 1e-6,
                p.willans_eff,
                p.mguk_deploy_max_j * 1e-6
            ));
        }
    }
    let peak = vehicle.peak_power_w();
    if power > 1.05 * peak {
        causes.push(format!(
            "the measured lap held up to {:.0} kW at the wheels over a second, the vehicle file '{}' gives \
             {:.0} kW: the vehicle file does not fit the car (power, mass or drag)",
            power * 1e-3,
            vehicle.name,
            peak * 1e-3
        ));
    }
    if causes.is_empty() {
        causes.push(
            "none found in the measured lap's energy or power; a conservative envelope or a \
             vehicle file that does not fit the car (drag, mass) are left"
                .to_string(),
        );
    }
    Some(format!(
        "{name} ({:.2} s) is {excess:.2} s ({:.1} %) slower than the measured lap ({measured:.2} s); \
         likely causes: {}",
        sol.lap_time_s,
        100.0 * excess / measured,
        causes.join("; ")
    ))
}

/// The span of time over which the measured lap's wheel power is averaged [s]: a car's
/// power is what it holds, not one node's noise (an accelerometer's at speed, or the
/// derivative of a speed), which had set "the measured lap needed at most" above the
/// power the lap ever held.
const POWER_WINDOW_S: f64 = 1.0;

/// The largest power at the wheels the measured lap held, m·a_p·v averaged over
/// [`POWER_WINDOW_S`] [W].
fn peak_wheel_power(table: &LapTable, m: f64) -> f64 {
    let p: Vec<f64> = table
        .a_p_mps2
        .iter()
        .zip(&table.v_mps)
        .map(|(a, v)| m * a * v)
        .collect();
    sustained_peak(&table.t_s, &p, POWER_WINDOW_S)
}

/// The largest time-weighted mean of `p` over a window of `window` s centred on a node
/// (times `t`, increasing); 0 for no nodes, the largest node when the nodes span less
/// than the window.
fn sustained_peak(t: &[f64], p: &[f64], window: f64) -> f64 {
    let n = t.len().min(p.len());
    if n < 2 || t[n - 1] - t[0] < window {
        return p[..n].iter().copied().fold(0.0, f64::max);
    }
    // Each node stands for the time half-way to its neighbours; a node without a finite
    // value stands for none.
    let dt: Vec<f64> = (0..n)
        .map(|i| {
            if p[i].is_finite() {
                0.5 * (t[(i + 1).min(n - 1)] - t[i.saturating_sub(1)])
            } else {
                0.0
            }
        })
        .collect();
    let p: Vec<f64> = p[..n]
        .iter()
        .map(|x| if x.is_finite() { *x } else { 0.0 })
        .collect();
    let (mut lo, mut hi) = (0, 0);
    let (mut sum_pt, mut sum_t) = (0.0, 0.0);
    let mut best = 0.0f64;
    for i in 0..n {
        while hi < n && t[hi] <= t[i] + 0.5 * window {
            sum_pt += p[hi] * dt[hi];
            sum_t += dt[hi];
            hi += 1;
        }
        while t[lo] < t[i] - 0.5 * window {
            sum_pt -= p[lo] * dt[lo];
            sum_t -= dt[lo];
            lo += 1;
        }
        // Only windows the lap holds whole: a half window at an end weighs its nodes double.
        let whole = t[i] - 0.5 * window >= t[0] && t[i] + 0.5 * window <= t[n - 1];
        if whole && sum_t > 0.0 {
            best = best.max(sum_pt / sum_t);
        }
    }
    best
}

/// The warning on a Problem 3 lap much faster than the measured one. Problem 3 keeps the
/// measured speed wherever the lap was grip-limited, so the time it gains is gained where
/// the car was power-limited: the vehicle file gives the car more power (or less drag or
/// mass) than it has, or the driver lifted on the straights.
pub fn faster_p3(
    sol: &Solution,
    table: &LapTable,
    vehicle: &Vehicle,
    identified: bool,
) -> Option<String> {
    let measured = table.euler_time_s;
    let gain = measured - sol.lap_time_s;
    if gain <= P3_FASTER_WARN * measured {
        return None;
    }
    let m = vehicle.chassis.mass_kg;
    let power = peak_wheel_power(table, m);
    let who = if identified {
        "the car identified from the log".to_string()
    } else {
        format!("the vehicle file '{}'", vehicle.name)
    };
    let advice = if identified {
        "the car was identified from this log, so its full-throttle rows show more power \
         than the car put down on this lap (a power that falls with speed or gear, or rows \
         read as full throttle that were not); give this car's vehicle file"
    } else {
        "use --identify-vehicle or this car's vehicle file"
    };
    Some(format!(
        "the optimal lap of Problem 3 ({:.2} s) is {gain:.2} s ({:.1} %) faster than the \
         measured lap ({measured:.2} s) although it keeps the measured speed wherever the lap \
         was grip-limited: {who} ({:.0} kW) likely does not fit the car (the \
         measured lap held at most {:.0} kW at the wheels over a second at {m:.0} kg), or the driver lifted \
         on the straights; {advice}",
        sol.lap_time_s,
        100.0 * gain / measured,
        vehicle.peak_power_w() * 1e-3,
        power * 1e-3
    ))
}

/// A fit failure as an error naming the input file and the signals to check: the
/// grip-limited set the fit got is made of the throttle (below its threshold) and the
/// propulsive accelerations (accel_long plus drag). Other errors pass unchanged.
pub fn explain_fit_error(
    e: Error,
    path: &Path,
    tel: &Telemetry,
    table: &LapTable,
    opts: &TableOptions,
) -> Error {
    let Error::Model { item, msg } = e else {
        return e;
    };
    let (t_lo, t_hi) = range(&table.throttle);
    let (a_lo, a_hi) = range(&table.a_long_mps2);
    let gl = table.grip_limited.iter().filter(|&&g| g).count();
    Error::input(
        path,
        "throttle",
        format!(
            "the envelope fit failed on the lap's {item}: {msg}. The set is the {} samples \
             ({gl} of {} grid nodes) with throttle < {} above {} m/s: check the throttle ({}; it spans \
             {t_lo:.3}..{t_hi:.3} over the lap, a fraction 0..1 is expected: percent needs \
             scale = 0.01 in the map) and accel_long ({}; it spans {a_lo:.1}..{a_hi:.1} m/s²)",
            table.gl_samples.len(),
            table.grip_limited.len(),
            opts.grip.throttle_threshold,
            opts.grip.min_speed_mps,
            source(tel, Signal::Throttle),
            source(tel, Signal::AccelLong)
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_power_a_lap_held_is_not_one_node_s_spike() {
        // 10 nodes a second at 300 kW, one node at 900 kW, then 2 s held at 400 kW.
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.1).collect();
        let p: Vec<f64> = (0..200)
            .map(|i| match i {
                50 => 900e3,
                120..=140 => 400e3,
                _ => 300e3,
            })
            .collect();
        let peak = sustained_peak(&t, &p, 1.0);
        assert!((peak - 400e3).abs() < 1.0, "{peak}");
        // The spike alone, spread over the 10 or 11 nodes of its second.
        let mut p_spike: Vec<f64> = p.iter().map(|x| x.min(300e3)).collect();
        p_spike[50] = 900e3;
        let peak = sustained_peak(&t, &p_spike, 1.0);
        assert!(
            (300e3 + 600e3 / 11.0 - 1.0..=300e3 + 600e3 / 10.0 + 1.0).contains(&peak),
            "{peak}"
        );
        // Nodes spanning less than the window: the largest node.
        assert_eq!(sustained_peak(&t[..5], &p_spike[..5], 1.0), 300e3);
        assert_eq!(sustained_peak(&[], &[], 1.0), 0.0);
        // A node without a value stands for no time; the windows after it still count.
        let mut p_nan = p.clone();
        p_nan[10] = f64::NAN;
        assert!((sustained_peak(&t, &p_nan, 1.0) - 400e3).abs() < 1.0);
        // A spike at the lap's start counts only in whole windows.
        let mut p_start = vec![300e3; 200];
        p_start[0] = 900e3;
        let peak = sustained_peak(&t, &p_start, 1.0);
        // (whole: 300 + 600·0.05/1.05 kW; a half window at the start read 354.5 kW)
        assert!((peak - (300e3 + 600e3 * 0.05 / 1.05)).abs() < 1.0, "{peak}");
    }
}
