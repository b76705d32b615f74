//! The default layout of the recording (time series on the left, the g-g diagram, the
//! track map and the summary on the right) and the summary text document.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    StateTimelineView, Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};

use super::style::speed_range;
use super::track::dv_limit;
use super::DISTANCE_TIMELINE;
use crate::study::Study;

pub(super) fn summary_markdown(study: &Study, dv_p1: Option<&[f64]>) -> String {
    let t = &study.table;
    let e = &study.envelope.envelope;
    let mut s = format!(
        "## {} — lap {}\n\n`{}`\n\nMeasured lap: {:.1} m, {} nodes at Δs = {:.4} m; {:.3} s clock, {:.3} s Euler sum.\n\n",
        study
            .input
            .file_name()
            .map_or_else(|| study.input.display().to_string(), |n| n.to_string_lossy().into_owned()),
        study.lap.number,
        study.input.display(),
        t.lap_length_m,
        t.n(),
        t.ds,
        t.clock_time_s,
        t.euler_time_s
    );
    if let Some(opt) = &study.optimal {
        s.push_str("| | lap time [s] | vs measured (Euler) |\n|---|---|---|\n");
        for (name, sol) in [("P1", &opt.p1), ("P3", &opt.p3)] {
            s.push_str(&format!(
                "| {name} | {:.3} | {:+.3} s ({:+.2} %) |\n",
                sol.lap_time_s,
                sol.lap_time_s - t.euler_time_s,
                100.0 * (sol.lap_time_s / t.euler_time_s - 1.0)
            ));
        }
        s.push('\n');
    } else {
        s.push_str("Problems 1 and 3 were not solved (`--no-solve`).\n\n");
    }
    s.push_str(&format!(
        "Envelope ({}): a_lat,max(v) = {:.4e}·v² + {:.4e}·v + {:.4} m/s², r⁺ = {:.4}, r⁻ = {:.4}, κ = {:.4}; shape: {}.\n\n",
        study.envelope.source, e.c1, e.c2, e.c3, e.r_pos, e.r_neg, study.envelope.kappa, e.shape_name()
    ));
    let (lo, hi) = speed_range(t);
    s.push_str(&format!(
        "**g-g diagram**: grip-limited samples coloured by speed (turbo, {lo:.0} m/s blue → {hi:.0} m/s red), fitted envelope at the labelled speeds; the markers follow the time cursor (white measured, orange P1, blue P3) with the envelope at the measured speed there. Screen y is −a_p: acceleration up, braking down.\n\n"
    ));
    match dv_p1 {
        Some(dv) => s.push_str(&format!(
            "**Track map**: coloured by Δv = v_P1 − v_measured (blue −{0:.1} m/s, grey 0, red +{0:.1} m/s: where P1 is faster); the white marker follows the time cursor.\n",
            dv_limit(dv)
        )),
        None => s.push_str(&format!(
            "**Track map**: coloured by measured speed (turbo, {lo:.0} → {hi:.0} m/s); the white marker follows the time cursor.\n"
        )),
    }
    s
}

/// Entities of `wanted` that were logged, as blueprint queries.
fn present(logged: &[String], wanted: &[&str]) -> Vec<String> {
    wanted
        .iter()
        .filter(|w| logged.iter().any(|l| l == *w))
        .map(|w| format!("/{w}"))
        .collect()
}

/// The default layout: time series on the left (speed, Δv, ΔT, grip-limited lanes, then
/// tabs of accelerations, power split, energy and driver inputs), the g-g diagram, the
/// track map and the summary on the right; distance is the default timeline.
pub(super) fn blueprint(logged: &[String], solved: bool) -> (Blueprint, Vec<String>) {
    let plots = std::cell::RefCell::new(Vec::new());
    let ts = |title: &str, wanted: &[&str]| -> Option<ContainerLike> {
        let c = present(logged, wanted);
        if c.is_empty() {
            return None;
        }
        let view: ContainerLike = TimeSeriesView::new(title).with_contents(c).into();
        if let ContainerLike::View(v) = &view {
            plots.borrow_mut().push(v.blueprint_path().to_string());
        }
        Some(view)
    };
    let mut left: Vec<(ContainerLike, f32)> = Vec::new();
    if let Some(v) = ts("Speed [m/s]", &["measured/speed", "p1/speed", "p3/speed"]) {
        left.push((v, 2.6));
    }
    if solved {
        let mut row = Vec::new();
        row.extend(ts(
            "Δv = v_opt − v_measured [m/s]",
            &["delta/p1/dv", "delta/p3/dv"],
        ));
        row.extend(ts(
            "Cumulative ΔT = t_opt − t_measured [s]",
            &["delta/p1/dt", "delta/p3/dt"],
        ));
        if !row.is_empty() {
            left.push((Horizontal::new(row).into(), 2.0));
        }
    }
    let lanes = present(
        logged,
        &[
            "measured/grip_limited",
            "p1/grip_limited",
            "p3/grip_limited",
        ],
    );
    if !lanes.is_empty() {
        left.push((
            StateTimelineView::new("Grip-limited")
                .with_contents(lanes)
                .into(),
            1.6,
        ));
    }
    // Energy management first (the point of Problems 1 and 3), then the accelerations.
    let mut tabs: Vec<ContainerLike> = Vec::new();
    for (key, label) in [("p1", "P1"), ("p3", "P3")] {
        let parts = ["engine", "mguk", "mguh"].map(|p| format!("energy/{key}/power/{p}"));
        let refs: Vec<&str> = parts.iter().map(String::as_str).collect();
        tabs.extend(ts(&format!("Power split {label} [kW]"), &refs));
    }
    tabs.extend(ts(
        "Battery energy [MJ]",
        &["energy/p1/battery", "energy/p3/battery"],
    ));
    tabs.extend(ts(
        "Fuel energy used [MJ]",
        &["energy/p1/fuel", "energy/p3/fuel"],
    ));
    tabs.extend(ts(
        "Friction brakes [kW]",
        &["energy/p1/power/brakes", "energy/p3/power/brakes"],
    ));
    tabs.extend(ts(
        "Lateral acceleration [m/s²]",
        &["measured/a_lat", "p1/a_lat", "p3/a_lat"],
    ));
    tabs.extend(ts(
        "Propulsive acceleration [m/s²]",
        &[
            "measured/a_p",
            "measured/a_long",
            "p1/a_p",
            "p3/a_p",
            "p1/a_p_pos",
            "p1/a_p_neg",
        ],
    ));
    tabs.extend(ts(
        "Driver inputs",
        &["measured/throttle", "measured/brake"],
    ));
    tabs.extend(ts("Curvature [1/m]", &["measured/curvature"]));
    if !tabs.is_empty() {
        left.push((Tabs::new(tabs).into(), 3.0));
    }
    let (views, shares): (Vec<ContainerLike>, Vec<f32>) = left.into_iter().unzip();
    let left = Vertical::new(views).with_row_shares(shares);

    let track_title = if solved {
        "Track map (colour: Δv of P1)"
    } else {
        "Track map (colour: speed)"
    };
    let right = Vertical::new([
        Spatial2DView::new("g-g diagram (a_lat →, a_p ↑)")
            .with_origin("/envelope")
            .into(),
        Spatial2DView::new(track_title).with_origin("/track").into(),
        TextDocumentView::new("Summary")
            .with_origin("/summary")
            .into(),
    ])
    .with_row_shares([4.0, 4.0, 2.4]);

    let layout =
        Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([3.0, 2.0]))
            .with_auto_views(false)
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_state(PanelState::Collapsed)
                    .with_timeline(DISTANCE_TIMELINE)
                    .with_play_state(PlayState::Paused),
            );
    (layout, plots.into_inner())
}
