//! The Rerun recording of `lapmcap sweep --out DIR` (`DIR/sweep.rrd`, issue 22): the
//! front (the minimum lap time against the fuel energy target, one series per battery
//! target — and per κ and mass when those are swept) and the marginal values dT/dE_f
//! and dT/dΔE_b (s/MJ) on the `fuel_kj` timeline (the fuel energy target in whole kJ:
//! Rerun plots scalars against a timeline, and a sequence timeline holds integers), with
//! a summary holding the table of the points and a layout of the three plots.
//!
//! Entity paths: `sweep/front/c<i>`, `sweep/dT_dfuel/c<i>`, `sweep/dT_dbattery/c<i>` (i
//! the curve, in the order of [`SweepReport::curves`]; each series is named by its
//! curve's label) and `sweep/summary`.

use std::fmt::Display;
use std::path::Path;

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, TextDocumentView,
    TimePanel, TimeSeriesView, Vertical,
};
use rerun::components::{MarkerShape, MediaType};
use rerun::{RecordingStreamBuilder, Scalars, SeriesLines, SeriesPoints, TextDocument, TimeColumn};

use super::style::{rgb, MGUH, MGUK, P1, P3};
use super::{finish, opt, rerun_error, send_blueprint, APPLICATION_ID};
use crate::error::{Error, Result};
use crate::study::SweepReport;

/// The timeline of a sweep's recording: the fuel energy target in whole kJ (sequence).
pub const FUEL_TIMELINE: &str = "fuel_kj";

/// One colour per curve, repeating.
const COLORS: [[u8; 3]; 6] = [P1, P3, MGUK, [235, 70, 70], MGUH, [225, 225, 225]];

/// The three plots of the recording: (entity group, view title, value of a row).
type Pick = fn(&(f64, f64, Option<f64>, Option<f64>)) -> Option<f64>;
const PLOTS: [(&str, &str, Pick); 3] = [
    (
        "front",
        "Lap time T* [s] against the fuel energy target [kJ]",
        |r| Some(r.1),
    ),
    ("dT_dfuel", "Marginal value of fuel dT/dE_f [s/MJ]", |r| r.2),
    (
        "dT_dbattery",
        "Marginal cost of the battery target dT/dΔE_b [s/MJ]",
        |r| r.3,
    ),
];

/// Writes the recording of `report` to `path` atomically, staged: complete but not yet
/// visible under `path` (commit it with the sweep's other outputs).
pub fn stage_sweep_rrd(path: &Path, report: &SweepReport) -> Result<crate::atomic::Staged> {
    use std::io::Write;
    let bytes = encode_sweep_rrd(path, report)?;
    let (staged, ()) = crate::atomic::stage(path, |f| {
        f.write_all(&bytes).map_err(|e| Error::io(path, e))
    })?;
    Ok(staged)
}

/// The complete `.rrd` file of a sweep (recording and blueprint, footer included);
/// `path` names the destination in error messages.
pub fn encode_sweep_rrd(path: &Path, report: &SweepReport) -> Result<Vec<u8>> {
    let fail = |e: &dyn Display| rerun_error(path, e);
    let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .enabled(true)
        .recording_name(format!("sweep of {}", report.input))
        .memory()
        .map_err(|e| fail(&e))?;
    let curves = report.curves();
    for (i, c) in curves.iter().enumerate() {
        let color = rgb(COLORS[i % COLORS.len()]);
        for (group, _, pick) in PLOTS {
            let rows: Vec<(i64, f64)> = c
                .rows
                .iter()
                .filter_map(|r| pick(r).map(|y| ((r.0 * 1000.0).round() as i64, y)))
                .collect();
            if rows.is_empty() {
                continue;
            }
            let entity = format!("sweep/{group}/c{i}");
            rec.log_static(
                entity.as_str(),
                &SeriesLines::new()
                    .with_names([c.label.as_str()])
                    .with_colors([color])
                    .with_widths([2.0]),
            )
            .map_err(|e| fail(&e))?;
            rec.log_static(
                entity.as_str(),
                &SeriesPoints::new()
                    .with_names([c.label.as_str()])
                    .with_colors([color])
                    .with_markers([MarkerShape::Circle])
                    .with_marker_sizes([3.0]),
            )
            .map_err(|e| fail(&e))?;
            let cols = Scalars::new(rows.iter().map(|r| r.1))
                .columns_of_unit_batches()
                .map_err(|e| fail(&e))?;
            rec.send_columns(
                entity.as_str(),
                [TimeColumn::new_sequence(
                    FUEL_TIMELINE,
                    rows.iter().map(|r| r.0),
                )],
                cols,
            )
            .map_err(|e| fail(&e))?;
        }
    }
    rec.log_static(
        "sweep/summary",
        &TextDocument::new(summary_markdown(report)).with_media_type(MediaType::markdown()),
    )
    .map_err(|e| fail(&e))?;
    let (layout, plots) = blueprint();
    send_blueprint(&rec, layout, &plots).map_err(|e| fail(&e))?;
    finish(rec, storage, path)
}

/// The summary: what was swept and the table of the points.
fn summary_markdown(r: &SweepReport) -> String {
    let mut s = format!(
        "## Sweep of `{}`\n\n{} points, {} nodes at Δs = {:.3} m (lap {:.1} m), vehicle {}, envelope {}. Solved: {} persistent, {} full path, {} failed.\n\nThe plots' x axis is the `{FUEL_TIMELINE}` timeline: the fuel energy target in kJ.\n\n",
        r.input,
        r.points.len(),
        r.n_nodes,
        r.ds_m,
        r.lap_length_m,
        r.vehicle,
        r.envelope_source,
        r.paths.persistent,
        r.paths.full,
        r.paths.failed
    );
    // κ and the mass only when they were swept: the table must fit its panel.
    let (k, m) = (r.kappa.len() > 1, r.mass_kg.len() > 1);
    let mut head = vec!["E_f [MJ]", "ΔE_b [MJ]"];
    head.extend(k.then_some("κ"));
    head.extend(m.then_some("mass [kg]"));
    head.extend([
        "T* [s]",
        "dT/dE_f [s/MJ]",
        "dT/dΔE_b [s/MJ]",
        "status",
        "tight",
    ]);
    s.push_str(&format!(
        "| {} |\n|{}\n",
        head.join(" | "),
        "---|".repeat(head.len())
    ));
    for p in &r.points {
        let mut row = vec![
            format!("{:.3}", p.fuel_mj),
            format!("{:.3}", p.battery_delta_mj),
        ];
        row.extend(k.then(|| format!("{:.3}", p.kappa)));
        row.extend(m.then(|| format!("{:.1}", p.mass_kg)));
        row.extend([
            opt(p.lap_time_s, 4),
            opt(p.dt_dfuel_s_per_mj, 5),
            opt(p.dt_dbattery_s_per_mj, 5),
            p.status.clone(),
            (if p.tight { "yes" } else { "no" }).to_string(),
        ]);
        s.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    s
}

/// The front on top, the two marginal values below it side by side, the summary at the
/// right; `fuel_kj` is the timeline.
fn blueprint() -> (Blueprint, Vec<String>) {
    let mut plots = Vec::new();
    let mut views: Vec<ContainerLike> = Vec::new();
    for (group, title, _) in PLOTS {
        let view: ContainerLike = TimeSeriesView::new(title)
            .with_contents([format!("/sweep/{group}/**")])
            .into();
        if let ContainerLike::View(v) = &view {
            plots.push(v.blueprint_path().to_string());
        }
        views.push(view);
    }
    let front = views.remove(0);
    let left = Vertical::new([front, Horizontal::new(views).into()]).with_row_shares([3.0, 2.0]);
    let layout = Blueprint::new(
        Horizontal::new([
            left.into(),
            TextDocumentView::new("Points of the sweep")
                .with_origin("/sweep/summary")
                .into(),
        ])
        .with_column_shares([3.0, 1.4]),
    )
    .with_auto_views(false)
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(
        TimePanel::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(FUEL_TIMELINE)
            .with_play_state(PlayState::Paused),
    );
    (layout, plots)
}
