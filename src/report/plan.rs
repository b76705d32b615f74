//! The figure of `lapmcap plan --out DIR` and of `lapmcap report --plan PLAN.json` (issue
//! 22): the plan lap by lap, six panels — the fuel energy target per lap (with the fuel
//! burnt and the equal share), the battery delta target per lap, the battery's state of
//! charge at each lap's end against the car's bounds and the finish floor, the lap times
//! (and the monolithic race's, when checked), and the race's marginal values of fuel
//! (mass-adjusted) and of the battery delta beside each lap's own duals — as PNG and SVG,
//! written as a set; and `report --plan`, which draws a plan's document into a page of its
//! own (or, with a LAP, into that lap's report) with the table of its laps, the race
//! times, the monolithic check, the fuel-mass sensitivity and the convergence.

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use super::plot::{padded, Draw, DrawResult, Panel, Series, GREEN, GREY, P1, P3, PURPLE, RED};
use super::sweep::stage_figures;
use super::{make, FigureInfo, Made};
use crate::atomic::{commit_all, stage};
use crate::error::{Error, Result};
use crate::study::{read_plan_json, read_sweep_json, PlanDocument, PlanReport};

/// `r` with a third more room at the top, where the legend goes.
fn with_legend_room(r: Range<f64>) -> Range<f64> {
    r.start..r.end + 0.35 * (r.end - r.start)
}

/// The plan lap by lap, six panels.
pub struct PlanFigure<'a> {
    pub doc: &'a PlanDocument,
}

impl Draw for PlanFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let d = self.doc;
        let n = d.laps.len() as f64;
        let laps = 0.5..n + 0.5;
        let share = d.fuel_total_mj / d.race_laps.max(1) as f64;
        let flat = |y: f64, from: f64| vec![(from, y), (n + 0.5, y)];
        let fuel = vec![
            Series::line("target", P1, d.per_lap(|l| l.fuel_mj)),
            Series::dots("", P1.to_rgba(), 4, d.per_lap(|l| l.fuel_mj)),
            Series::dots("burnt", P3.to_rgba(), 3, d.per_lap(|l| l.fuel_used_mj)),
            Series::line("equal share", GREY, flat(share, 0.5)),
        ];
        let delta = vec![
            Series::line(
                "target (> 0 charges)",
                GREEN,
                d.per_lap(|l| l.battery_delta_mj),
            ),
            Series::dots("", GREEN.to_rgba(), 4, d.per_lap(|l| l.battery_delta_mj)),
            Series::line("charge-neutral", GREY, flat(0.0, 0.5)),
        ];
        let mut soc_pts = vec![(0.0, d.battery_start_mj)];
        soc_pts.extend(d.per_lap(|l| l.battery_end_mj));
        let mut soc = vec![
            Series::line("at the lap's end", P3, soc_pts.clone()),
            Series::dots("", P3.to_rgba(), 4, soc_pts),
            Series::dots(
                "lowest and highest in the lap",
                PURPLE.mix(0.6),
                2,
                d.per_lap(|l| l.battery_low_mj)
                    .into_iter()
                    .chain(d.per_lap(|l| l.battery_high_mj))
                    .collect(),
            ),
            Series::line(
                "finish floor",
                GREY,
                vec![
                    (n - 0.5, d.battery_end_min_mj),
                    (n + 0.5, d.battery_end_min_mj),
                ],
            ),
        ];
        if let (Some(lo), Some(hi)) = (d.battery_min_mj, d.battery_max_mj) {
            soc.push(Series::line("the car's bounds", RED, flat(lo, -0.5)));
            soc.push(Series::line("", RED, flat(hi, -0.5)));
        }
        let mut time = vec![
            Series::line("plan", P1, d.per_lap(|l| l.lap_time_s)),
            Series::dots("", P1.to_rgba(), 4, d.per_lap(|l| l.lap_time_s)),
        ];
        if let Some(m) = &d.monolithic {
            time.push(Series::dots(
                "one SOCP (monolithic)",
                RED.to_rgba(),
                2,
                m.lap_time_s
                    .iter()
                    .enumerate()
                    .map(|(i, t)| ((i + 1) as f64, *t))
                    .collect(),
            ));
        }
        let fuel_value = vec![
            Series::line(
                "race (mass-adjusted)",
                RED,
                d.per_lap(|l| l.fuel_value_s_per_mj),
            ),
            Series::dots("", RED.to_rgba(), 4, d.per_lap(|l| l.fuel_value_s_per_mj)),
            Series::dots(
                "the lap's dual dT/dE_f",
                P1.to_rgba(),
                3,
                d.per_lap(|l| l.dt_dfuel_s_per_mj),
            ),
        ];
        let battery_value = vec![
            Series::line(
                "race (with the later laps)",
                GREEN,
                d.per_lap(|l| l.battery_value_s_per_mj),
            ),
            Series::dots(
                "",
                GREEN.to_rgba(),
                4,
                d.per_lap(|l| l.battery_value_s_per_mj),
            ),
            Series::dots(
                "the lap's dual dT/dΔE_b",
                P1.to_rgba(),
                3,
                d.per_lap(|l| l.dt_dbattery_s_per_mj),
            ),
        ];
        let panels = [
            (
                "Fuel energy target per lap",
                "lap",
                "fuel [MJ]",
                laps.clone(),
                fuel,
            ),
            (
                "Battery delta target per lap",
                "lap",
                "ΔE_b [MJ]",
                laps.clone(),
                delta,
            ),
            (
                "Battery state of charge against its bounds",
                "end of lap (0: the start)",
                "state of charge [MJ]",
                -0.5..n + 0.5,
                soc,
            ),
            ("Lap time", "lap", "lap time [s]", laps.clone(), time),
            (
                "Marginal value of fuel",
                "lap",
                "s per MJ",
                laps.clone(),
                fuel_value,
            ),
            (
                "Marginal value of the battery delta",
                "lap",
                "s per MJ",
                laps,
                battery_value,
            ),
        ];
        let areas = root.split_evenly((2, 3));
        for (a, (title, x_desc, y_desc, x, series)) in areas.iter().zip(panels) {
            let y = with_legend_room(padded(
                series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
            ));
            Panel {
                title: title.into(),
                x_desc: x_desc.into(),
                y_desc: y_desc.into(),
                x: Some(x),
                y: Some(y),
                series,
                legend: Some(SeriesLabelPosition::UpperRight),
                x_integer: true,
                tidy_y: true,
                ..Panel::default()
            }
            .draw(a)?;
        }
        Ok(())
    }
}

/// The plan's figure, rendered: `plan_laps` (files under `dir`).
pub fn plan_figures(doc: &PlanDocument, dir: &Path) -> Result<Vec<Made>> {
    Ok(vec![make(
        dir,
        "plan_laps",
        "The race energy plan lap by lap",
        "Fuel and battery delta targets per lap (with the fuel burnt and the equal share), the battery's state of charge at each lap's end against the car's bounds and the finish floor, lap times, and the race's marginal values of fuel and battery energy per lap beside each lap's own duals.",
        (1500, 900),
        &PlanFigure { doc },
    )?])
}

/// Draws the plan's figure into `dir` (created if missing): `plan_laps`, PNG and SVG,
/// committed as a set.
pub fn write_plan_figures(report: &PlanReport, dir: &Path) -> Result<Vec<FigureInfo>> {
    let doc = PlanDocument::of(report)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let made = plan_figures(&doc, dir)?;
    commit_all(stage_figures(&made)?)?;
    Ok(made.into_iter().map(|m| m.info).collect())
}

/// What `lapmcap report --plan PLAN.json` (without a LAP) wrote.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReportWritten {
    /// The plan document drawn.
    pub plan: PathBuf,
    pub index: PathBuf,
    pub figures: Vec<FigureInfo>,
    /// Laps in the table, and the race time.
    pub laps: usize,
    pub race_time_s: f64,
    /// The sweep document drawn after the plan (`report --plan P.json --sweep S.json`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<PathBuf>,
}

/// Draws the plan read from `plan_json` into `dir`: its figure as PNG and SVG and an
/// `index.html` with it, the race and the table of its laps (then the section of the
/// sweep read from `sweep_json`, when given), committed as a set.
pub fn write_plan_report(
    plan_json: &Path,
    sweep_json: Option<&Path>,
    dir: &Path,
) -> Result<PlanReportWritten> {
    use std::io::Write as _;
    let doc = read_plan_json(plan_json)?;
    let sweep = sweep_json.map(read_sweep_json).transpose()?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut made = plan_figures(&doc, dir)?;
    let index = dir.join("index.html");
    let mut page = super::html::plan_page(&doc, plan_json, &made);
    if let Some(r) = &sweep {
        let extra = super::sweep::sweep_figures(r, dir)?;
        super::html::append_section(&mut page, &super::html::sweep_section(r, &extra));
        made.extend(extra);
    }
    let mut staged = stage_figures(&made)?;
    staged.push(
        stage(&index, |f| {
            f.write_all(page.as_bytes())
                .map_err(|e| Error::io(&index, e))
        })?
        .0,
    );
    commit_all(staged)?;
    Ok(PlanReportWritten {
        plan: plan_json.to_path_buf(),
        index,
        figures: made.into_iter().map(|m| m.info).collect(),
        laps: doc.laps.len(),
        race_time_s: doc.race_time_s,
        sweep: sweep_json.map(Path::to_path_buf),
    })
}
