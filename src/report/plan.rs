//! The figure of `lapmcap plan --out DIR` (issue 22): the plan lap by lap, four panels —
//! the fuel per lap (planned against the equal share), the battery state of charge at
//! each lap's end with its delta, the lap times, and the race's marginal values of fuel
//! (mass-adjusted) and battery per lap — as PNG and SVG, written as a set.

use std::io::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{Draw, DrawResult, Panel, Series, GREEN, GREY, P1, P3, RED};
use super::{make, FigureInfo};
use crate::atomic::{commit_all, stage};
use crate::error::{Error, Result};
use crate::study::PlanReport;

/// The plan lap by lap, four panels.
pub struct PlanFigure<'a> {
    pub report: &'a PlanReport,
}

impl Draw for PlanFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let r = self.report;
        let laps = &r.laps;
        let x = |f: &dyn Fn(&crate::ocp::plan::LapPlan) -> f64| -> Vec<(f64, f64)> {
            laps.iter().map(|l| (l.lap as f64, f(l))).collect()
        };
        let share = r.fuel_total_mj / r.race_laps.max(1) as f64;
        let mut soc = vec![(0.0, r.battery_start_mj)];
        soc.extend(x(&|l| l.battery_end_mj));
        let panels = [
            (
                "Fuel energy per lap",
                "fuel [MJ]",
                vec![
                    Series::line("plan", P1, x(&|l| l.fuel_mj)),
                    Series::dots("", P1.to_rgba(), 3, x(&|l| l.fuel_mj)),
                    Series::line("equal share", GREY, x(&|_| share)),
                ],
            ),
            (
                "Battery state of charge at each lap's end",
                "state of charge [MJ]",
                vec![
                    Series::line("state of charge", P3, soc.clone()),
                    Series::dots("", P3.to_rgba(), 3, soc),
                    Series::line("delta per lap", GREEN, x(&|l| l.battery_delta_mj)),
                ],
            ),
            (
                "Lap time",
                "lap time [s]",
                vec![
                    Series::line("plan", P1, x(&|l| l.lap_time_s)),
                    Series::dots("", P1.to_rgba(), 3, x(&|l| l.lap_time_s)),
                ],
            ),
            (
                "Marginal values for the race",
                "s per MJ",
                vec![
                    Series::line("fuel (mass-adjusted)", RED, x(&|l| l.fuel_value_s_per_mj)),
                    Series::dots("", RED.to_rgba(), 3, x(&|l| l.fuel_value_s_per_mj)),
                    Series::line("battery delta", GREEN, x(&|l| l.battery_value_s_per_mj)),
                    Series::dots("", GREEN.to_rgba(), 3, x(&|l| l.battery_value_s_per_mj)),
                ],
            ),
        ];
        let areas = root.split_evenly((2, 2));
        for (a, (title, y_desc, series)) in areas.iter().zip(panels) {
            Panel {
                title: title.into(),
                x_desc: "lap".into(),
                y_desc: y_desc.into(),
                series,
                legend: Some(SeriesLabelPosition::UpperRight),
                ..Panel::default()
            }
            .draw(a)?;
        }
        Ok(())
    }
}

/// Draws the plan's figure into `dir` (created if missing): `plan_laps`, PNG and SVG,
/// committed as a set.
pub fn write_plan_figures(report: &PlanReport, dir: &Path) -> Result<Vec<FigureInfo>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let made = vec![make(
        dir,
        "plan_laps",
        "The race energy plan lap by lap",
        "Fuel per lap against the equal share, the battery's state of charge, lap times and the race's marginal values of fuel and battery energy per lap.",
        (1400, 900),
        &PlanFigure { report },
    )?];
    let mut staged = Vec::new();
    for m in &made {
        for (path, b) in [
            (&m.info.png, m.rendered.png.as_slice()),
            (&m.info.svg, m.rendered.svg.as_bytes()),
        ] {
            staged.push(stage(path, |f| f.write_all(b).map_err(|e| Error::io(path, e)))?.0);
        }
    }
    commit_all(staged)?;
    Ok(made.into_iter().map(|m| m.info).collect())
}
