//! The series along the lap: the measured lap (speed, accelerations, driver inputs,
//! curvature, grip-limited lanes) and each optimum (speed, accelerations, grip-limited
//! lanes, Δv and ΔT against the measurement, battery and fuel energy, power split).

use super::style::*;
use super::{Axis, Writer};
use crate::error::Result;
use crate::lap::LapTable;
use crate::ocp::Solution;
use crate::study::Delta;

pub(super) fn log_measured(w: &mut Writer<'_>, t: &LapTable, nodes: &Axis) -> Result<()> {
    let m = "measured";
    // Measured lines are drawn wider, so they stay visible under an optimum that follows them.
    w.series(
        "measured/speed",
        nodes,
        &t.v_mps,
        "v measured [m/s]",
        MEASURED,
        3.5,
    )?;
    w.series(
        "measured/a_lat",
        nodes,
        &t.a_lat_mps2,
        "a_lat measured [m/s²]",
        MEASURED,
        3.0,
    )?;
    w.series(
        "measured/a_p",
        nodes,
        &t.a_p_mps2,
        "a_p measured [m/s²]",
        MEASURED,
        3.0,
    )?;
    w.series(
        "measured/a_long",
        nodes,
        &t.a_long_mps2,
        "a_long measured [m/s²]",
        [150, 150, 150],
        1.0,
    )?;
    w.series(
        "measured/throttle",
        nodes,
        &t.throttle,
        "throttle [0..1]",
        MGUK,
        1.5,
    )?;
    if let Some(b) = &t.brake {
        w.series("measured/brake", nodes, b, "brake [0..1]", ENGINE, 1.5)?;
    }
    w.series(
        "measured/curvature",
        nodes,
        &t.gamma_1pm,
        "curvature γ [1/m]",
        MEASURED,
        1.5,
    )?;
    w.grip_state(&format!("{m}/grip_limited"), nodes, &t.grip_limited)
}

/// Logs one optimum and its differences `d` to the measurement.
pub(super) fn log_solution(
    w: &mut Writer<'_>,
    t: &LapTable,
    nodes: &Axis,
    key: &str,
    sol: &Solution,
    d: &Delta,
) -> Result<()> {
    let (label, color) = problem_style(key);
    let states = Axis::states(t);
    w.series(
        &format!("{key}/speed"),
        nodes,
        &sol.v_mps,
        &format!("v {label} [m/s]"),
        color,
        2.0,
    )?;
    w.series(
        &format!("{key}/a_lat"),
        nodes,
        &sol.a_lat_mps2,
        &format!("a_lat {label} [m/s²]"),
        color,
        1.5,
    )?;
    w.series(
        &format!("{key}/a_p"),
        nodes,
        &sol.a_p_mps2,
        &format!("a_p {label} [m/s²]"),
        color,
        1.5,
    )?;
    for (part, values, what) in [
        ("a_p_pos", &sol.a_p_pos_mps2, "a_p⁺"),
        ("a_p_neg", &sol.a_p_neg_mps2, "a_p⁻"),
    ] {
        if let Some(v) = values {
            w.series(
                &format!("{key}/{part}"),
                nodes,
                v,
                &format!("{what} {label} [m/s²]"),
                shade(color, 0.6),
                1.0,
            )?;
        }
    }
    w.grip_state(&format!("{key}/grip_limited"), nodes, &sol.grip_limited)?;

    w.series(
        &format!("delta/{key}/dv"),
        nodes,
        &d.dv,
        &format!("Δv {label} − measured [m/s]"),
        color,
        2.0,
    )?;
    w.series(
        &format!("delta/{key}/dt"),
        &states,
        &d.dt,
        &format!("ΔT {label} − measured [s]"),
        color,
        2.0,
    )?;

    for (part, values, what, c) in [
        ("battery", &sol.batt_energy_j, "battery energy", color),
        (
            "fuel",
            &sol.fuel_energy_j,
            "fuel energy used",
            shade(color, 0.6),
        ),
    ] {
        if let Some(e) = values {
            let mj: Vec<f64> = e.iter().map(|j| j * 1e-6).collect();
            w.series(
                &format!("energy/{key}/{part}"),
                &states,
                &mj,
                &format!("{what} {label} [MJ]"),
                c,
                2.0,
            )?;
        }
    }
    let kw = |p: &[f64], sign: f64| p.iter().map(|w| sign * w * 1e-3).collect::<Vec<_>>();
    // The friction brakes (MW) go to their own plot, the power unit's split to another.
    let mut split: Vec<(&str, Vec<f64>, &str, [u8; 3])> =
        vec![("engine", kw(&sol.engine_power_w, 1.0), "engine", ENGINE)];
    if let Some(p) = &sol.mguk_power_w {
        split.push(("mguk", kw(p, 1.0), "MGU-K", MGUK));
    }
    if let Some(p) = &sol.mguh_power_w {
        split.push(("mguh", kw(p, 1.0), "MGU-H", MGUH));
    }
    split.push((
        "brakes",
        kw(&sol.brake_power_w, 1.0),
        "friction brakes (dissipated)",
        if key == "p3" {
            shade(BRAKES, 0.6)
        } else {
            BRAKES
        },
    ));
    for (part, values, what, c) in split {
        w.series(
            &format!("energy/{key}/power/{part}"),
            nodes,
            &values,
            &format!("{what} {label} [kW]"),
            c,
            1.5,
        )?;
    }
    Ok(())
}
