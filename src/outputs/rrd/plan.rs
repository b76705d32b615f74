//! The Rerun recording of `lapmcap plan --out DIR` (`DIR/plan.rrd`, issue 22): the plan
//! lap by lap on the `lap` sequence timeline (the lap number, 1..L) — the fuel energy
//! target, the battery delta target, the battery's state of charge at each lap's end with
//! the car's bounds and the finish floor, the lap time (and the monolithic race's, when
//! checked) and the race's marginal values of fuel (mass-adjusted) and of the battery
//! delta beside each lap's own duals — with a summary holding the race times, the
//! fuel-mass sensitivity, the convergence and the table of the laps, and a layout of the
//! six plots. Written like the sweep's recording (`sweep.rs`).
//!
//! Entity paths (one series each, named): `plan/fuel/target`,
//! `plan/battery_delta/target`, `plan/battery/end`, `plan/battery/min`, `plan/battery/max`,
//! `plan/battery/finish_floor`, `plan/lap_time/plan`, `plan/lap_time/monolithic`,
//! `plan/fuel_value/race`, `plan/fuel_value/lap_dual`, `plan/battery_value/race`,
//! `plan/battery_value/lap_dual` and `plan/summary`.

use std::fmt::Display;
use std::path::Path;

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, TextDocumentView,
    TimePanel, TimeSeriesView,
};
use rerun::components::{MarkerShape, MediaType};
use rerun::{RecordingStreamBuilder, Scalars, SeriesLines, SeriesPoints, TextDocument, TimeColumn};

use super::style::{rgb, MGUH, MGUK, P1, P3};
use super::{finish, opt, rerun_error, send_blueprint_over, APPLICATION_ID};
use crate::error::{Error, Result};
use crate::study::PlanDocument;
use rerun::datatypes::{TimeInt, TimeRange, TimeRangeBoundary};

/// The timeline of a plan's recording: the lap number, 1..L (sequence).
pub const LAP_TIMELINE: &str = "lap";

const RED: [u8; 3] = [235, 70, 70];
const GREY: [u8; 3] = [170, 170, 170];

/// The six plots: (entity group, view title).
const PLOTS: [(&str, &str); 6] = [
    ("fuel", "Fuel energy target per lap [MJ]"),
    (
        "battery_delta",
        "Battery delta target per lap [MJ] (> 0 charges)",
    ),
    ("battery", "Battery state of charge at each lap's end [MJ]"),
    ("lap_time", "Lap time [s]"),
    ("fuel_value", "Marginal value of fuel [s/MJ]"),
    (
        "battery_value",
        "Marginal value of the battery delta [s/MJ]",
    ),
];

/// One series of the recording: entity, name, colour, one value per lap.
struct Line {
    entity: &'static str,
    name: &'static str,
    color: [u8; 3],
    values: Vec<f64>,
}

/// Every series of the recording of `d`, in the order of [`PLOTS`].
fn lines(d: &PlanDocument) -> Vec<Line> {
    let col = |f: fn(&crate::study::LapDoc) -> f64| d.laps.iter().map(f).collect::<Vec<_>>();
    let every = |v: f64| vec![v; d.laps.len()];
    let mut out = vec![
        Line {
            entity: "plan/fuel/target",
            name: "fuel energy target",
            color: P1,
            values: col(|l| l.fuel_mj),
        },
        Line {
            entity: "plan/battery_delta/target",
            name: "battery delta target",
            color: MGUK,
            values: col(|l| l.battery_delta_mj),
        },
        Line {
            entity: "plan/battery/end",
            name: "state of charge at the lap's end",
            color: P3,
            values: col(|l| l.battery_end_mj),
        },
    ];
    if let (Some(lo), Some(hi)) = (d.battery_min_mj, d.battery_max_mj) {
        out.push(Line {
            entity: "plan/battery/min",
            name: "the car's lowest charge",
            color: RED,
            values: every(lo),
        });
        out.push(Line {
            entity: "plan/battery/max",
            name: "the car's highest charge",
            color: RED,
            values: every(hi),
        });
    }
    out.push(Line {
        entity: "plan/battery/finish_floor",
        name: "finish floor",
        color: GREY,
        values: every(d.battery_end_min_mj),
    });
    out.push(Line {
        entity: "plan/lap_time/plan",
        name: "lap time of the plan",
        color: P1,
        values: col(|l| l.lap_time_s),
    });
    if let Some(m) = d
        .monolithic
        .as_ref()
        .filter(|m| m.lap_time_s.len() == d.laps.len())
    {
        out.push(Line {
            entity: "plan/lap_time/monolithic",
            name: "lap time as one SOCP (monolithic)",
            color: RED,
            values: m.lap_time_s.clone(),
        });
    }
    out.extend([
        Line {
            entity: "plan/fuel_value/race",
            name: "race value of fuel (mass-adjusted)",
            color: RED,
            values: col(|l| l.fuel_value_s_per_mj),
        },
        Line {
            entity: "plan/fuel_value/lap_dual",
            name: "the lap's dual dT/dE_f",
            color: MGUH,
            values: col(|l| l.dt_dfuel_s_per_mj),
        },
        Line {
            entity: "plan/battery_value/race",
            name: "race value of the battery delta",
            color: MGUK,
            values: col(|l| l.battery_value_s_per_mj),
        },
        Line {
            entity: "plan/battery_value/lap_dual",
            name: "the lap's dual dT/dΔE_b",
            color: MGUH,
            values: col(|l| l.dt_dbattery_s_per_mj),
        },
    ]);
    out
}

/// Writes the recording of `doc` to `path` atomically, staged: complete but not yet
/// visible under `path` (commit it with the plan's other outputs).
pub fn stage_plan_rrd(path: &Path, doc: &PlanDocument) -> Result<crate::atomic::Staged> {
    use std::io::Write;
    let bytes = encode_plan_rrd(path, doc)?;
    let (staged, ()) = crate::atomic::stage(path, |f| {
        f.write_all(&bytes).map_err(|e| Error::io(path, e))
    })?;
    Ok(staged)
}

/// The complete `.rrd` file of a plan (recording and blueprint, footer included); `path`
/// names the destination in error messages.
pub fn encode_plan_rrd(path: &Path, d: &PlanDocument) -> Result<Vec<u8>> {
    let fail = |e: &dyn Display| rerun_error(path, e);
    let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .enabled(true)
        .recording_name(format!("plan of {} laps on {}", d.race_laps, d.input))
        .memory()
        .map_err(|e| fail(&e))?;
    let laps: Vec<i64> = d.laps.iter().map(|l| l.lap as i64).collect();
    for line in lines(d) {
        let color = rgb(line.color);
        rec.log_static(
            line.entity,
            &SeriesLines::new()
                .with_names([line.name])
                .with_colors([color])
                .with_widths([2.0]),
        )
        .map_err(|e| fail(&e))?;
        rec.log_static(
            line.entity,
            &SeriesPoints::new()
                .with_names([line.name])
                .with_colors([color])
                .with_markers([MarkerShape::Circle])
                .with_marker_sizes([4.0]),
        )
        .map_err(|e| fail(&e))?;
        let cols = Scalars::new(line.values.iter().copied())
            .columns_of_unit_batches()
            .map_err(|e| fail(&e))?;
        rec.send_columns(
            line.entity,
            [TimeColumn::new_sequence(LAP_TIMELINE, laps.iter().copied())],
            cols,
        )
        .map_err(|e| fail(&e))?;
    }
    rec.log_static(
        "plan/summary",
        &TextDocument::new(summary_markdown(d)).with_media_type(MediaType::markdown()),
    )
    .map_err(|e| fail(&e))?;
    let (layout, views) = blueprint();
    // Each plot's values with room below them, where the viewer puts the legend.
    let series = lines(d);
    let plots: Vec<(String, Option<[f64; 2]>)> = views
        .into_iter()
        .zip(PLOTS)
        .map(|(view, (group, _))| {
            let prefix = format!("plan/{group}/");
            let (lo, hi) = series
                .iter()
                .filter(|l| l.entity.starts_with(&prefix))
                .flat_map(|l| l.values.iter().copied())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                });
            let span = if hi - lo > 1e-9 * hi.abs().max(1.0) {
                hi - lo
            } else {
                hi.abs().max(1.0) * 0.01
            };
            (
                view,
                lo.is_finite()
                    .then_some([lo - 0.45 * span, hi + 0.08 * span]),
            )
        })
        .collect();
    // Half a lap's room is not a sequence step: one lap either side, so the first and the
    // last lap's points are not cut by the plot's edges.
    let laps_range = TimeRange {
        start: TimeRangeBoundary::Absolute(TimeInt(0)),
        end: TimeRangeBoundary::Absolute(TimeInt(d.laps.len() as i64 + 1)),
    };
    send_blueprint_over(&rec, layout, &plots, laps_range).map_err(|e| fail(&e))?;
    finish(rec, storage, path)
}

/// The summary: the race, its times, the fuel-mass sensitivity, the convergence and the
/// table of the laps.
fn summary_markdown(d: &PlanDocument) -> String {
    let mut s = format!(
        "## Plan of {} laps on `{}`\n\n{} nodes at Δs = {:.3} m (lap {:.1} m), vehicle {}, envelope {}. Fuel total {:.3} MJ; battery {:.3} MJ at the start, at least {:.3} MJ at the finish; fuel mass {}; κ {:.4} to {:.4}.\n\nThe plots' x axis is the `{LAP_TIMELINE}` timeline: the lap number.\n\n",
        d.race_laps,
        d.input,
        d.n_nodes,
        d.ds_m,
        d.lap_length_m,
        d.vehicle,
        d.envelope_source,
        d.fuel_total_mj,
        d.battery_start_mj,
        d.battery_end_min_mj,
        if d.fuel_mass { "on" } else { "off" },
        d.kappa_first,
        d.kappa_last
    );
    s.push_str(&format!(
        "**Race time {:.4} s**; equal split {} s (gain {} s)",
        d.race_time_s,
        opt(d.equal_split_race_time_s, 4),
        opt(d.gain_over_equal_split_s, 4)
    ));
    if let Some(m) = &d.monolithic {
        s.push_str(&format!(
            "; monolithic {:.4} s (plan − monolithic {:.2e} s, {:.2e} of the race)",
            m.race_time_s, m.difference_s, m.difference_rel
        ));
    }
    s.push_str(&format!(
        ".\n\nFuel-mass sensitivity {:.5} s/kg/lap ({:.5} with the grip loss per kg). {}\n\n{} after {} iterations: {}.\n\n",
        d.fuel_mass_s_per_kg_lap,
        d.fuel_mass_with_grip_s_per_kg_lap,
        d.tyre_load_note,
        if d.converged { "Converged" } else { "Not converged" },
        d.iterations.len(),
        d.stop
    ));
    s.push_str("| lap | E_f [MJ] | ΔE_b [MJ] | E_b end [MJ] | mass [kg] | κ | T [s] | fuel value [s/MJ] | battery value [s/MJ] | binding |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for l in &d.laps {
        s.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.2} | {:.4} | {:.4} | {:.5} | {:.5} | {} |\n",
            l.lap,
            l.fuel_mj,
            l.battery_delta_mj,
            l.battery_end_mj,
            l.mass_kg,
            l.kappa,
            l.lap_time_s,
            l.fuel_value_s_per_mj,
            l.battery_value_s_per_mj,
            if l.binding.is_empty() {
                "–".to_string()
            } else {
                l.binding.join(", ")
            }
        ));
    }
    s
}

/// The six plots in a grid of three columns, the summary at the right; `lap` is the
/// timeline.
fn blueprint() -> (Blueprint, Vec<String>) {
    let mut plots = Vec::new();
    let mut views: Vec<ContainerLike> = Vec::new();
    for (group, title) in PLOTS {
        let view: ContainerLike = TimeSeriesView::new(title)
            .with_contents([format!("/plan/{group}/**")])
            .into();
        if let ContainerLike::View(v) = &view {
            plots.push(v.blueprint_path().to_string());
        }
        views.push(view);
    }
    let layout = Blueprint::new(
        Horizontal::new([
            Grid::new(views).with_grid_columns(3).into(),
            TextDocumentView::new("The plan")
                .with_origin("/plan/summary")
                .into(),
        ])
        .with_column_shares([3.0, 1.2]),
    )
    .with_auto_views(false)
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(
        TimePanel::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(LAP_TIMELINE)
            .with_play_state(PlayState::Paused),
    );
    (layout, plots)
}
