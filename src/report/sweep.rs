//! The figures of `lapmcap sweep --out DIR` (issue 22): the front (optimal lap time
//! against the fuel energy target, one curve per battery target — and per κ and mass
//! when those are swept) and the marginal values dT/dE_f and dT/dΔE_b (s/MJ, from the
//! duals) against the fuel energy, each as PNG and SVG, written as a set; and
//! `lapmcap report --sweep SWEEP.json`, which draws a sweep's document into a page of
//! its own (or, with a LAP, into that lap's report) with the table of its points.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{Draw, DrawResult, Panel, Series, GREEN, GREY, MEASURED, P1, P3, PURPLE, RED};
use super::{make, FigureInfo, Made};
use crate::atomic::{commit_all, stage, Staged};
use crate::error::{Error, Result};
use crate::study::{read_sweep_json, SweepReport};
use serde::Serialize;

const COLORS: [RGBColor; 7] = [P1, P3, GREEN, RED, PURPLE, GREY, MEASURED];

/// Lap time against the fuel energy target.
pub struct FrontFigure<'a> {
    pub report: &'a SweepReport,
}

impl Draw for FrontFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut series = Vec::new();
        for (i, c) in self.report.curves().iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let pts: Vec<(f64, f64)> = c.rows.iter().map(|r| (r.0, r.1)).collect();
            series.push(Series::line(&c.label, color, pts.clone()));
            series.push(Series::dots("", color.to_rgba(), 3, pts));
        }
        Panel {
            title: "Minimum lap time against the fuel energy target (Problem 1)".into(),
            x_desc: "fuel energy target E_f [MJ]".into(),
            y_desc: "lap time T* [s]".into(),
            series,
            legend: Some(SeriesLabelPosition::UpperRight),
            ..Panel::default()
        }
        .draw(root)
    }
}

/// dT/dE_f and dT/dΔE_b against the fuel energy target, side by side.
pub struct MarginalFigure<'a> {
    pub report: &'a SweepReport,
}

impl Draw for MarginalFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let areas = root.split_evenly((1, 2));
        let cs = self.report.curves();
        // The fuel dual rises to 0 and the battery dual falls to 0 as fuel grows: each
        // legend goes in the corner its curves leave free.
        for (a, (title, y_desc, pick, legend)) in areas.iter().zip([
            (
                "Marginal value of fuel energy",
                "dT/dE_f [s/MJ]",
                (|r: &(f64, f64, Option<f64>, Option<f64>)| r.2) as fn(&_) -> Option<f64>,
                SeriesLabelPosition::LowerRight,
            ),
            (
                "Marginal cost of the battery target",
                "dT/dΔE_b [s/MJ]",
                |r: &(f64, f64, Option<f64>, Option<f64>)| r.3,
                SeriesLabelPosition::UpperRight,
            ),
        ]) {
            let mut series = Vec::new();
            for (i, c) in cs.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                let pts: Vec<(f64, f64)> = c
                    .rows
                    .iter()
                    .filter_map(|r| pick(r).map(|y| (r.0, y)))
                    .collect();
                series.push(Series::line(&c.label, color, pts.clone()));
                series.push(Series::dots("", color.to_rgba(), 3, pts));
            }
            Panel {
                title: title.into(),
                x_desc: "fuel energy target E_f [MJ]".into(),
                y_desc: y_desc.into(),
                series,
                legend: Some(legend),
                ..Panel::default()
            }
            .draw(a)?;
        }
        Ok(())
    }
}

/// The sweep's figures, rendered: `sweep_front` and `sweep_marginal` (files under `dir`).
pub fn sweep_figures(report: &SweepReport, dir: &Path) -> Result<Vec<Made>> {
    Ok(vec![
        make(
            dir,
            "sweep_front",
            "Lap time against fuel energy",
            "The minimum lap time of Problem 1 at each fuel energy target, one curve per battery delta target.",
            (1100, 700),
            &FrontFigure { report },
        )?,
        make(
            dir,
            "sweep_marginal",
            "Marginal values of energy",
            "dT/dE_f and dT/dΔE_b from the duals of the target rows at each point, s per MJ.",
            (1400, 600),
            &MarginalFigure { report },
        )?,
    ])
}

/// Each figure's PNG and SVG, staged.
pub(super) fn stage_figures(made: &[Made]) -> Result<Vec<Staged>> {
    let mut staged = Vec::new();
    for m in made {
        for (path, b) in [
            (&m.info.png, m.rendered.png.as_slice()),
            (&m.info.svg, m.rendered.svg.as_bytes()),
        ] {
            staged.push(stage(path, |f| f.write_all(b).map_err(|e| Error::io(path, e)))?.0);
        }
    }
    Ok(staged)
}

/// Draws the sweep's figures into `dir` (created if missing): `sweep_front` and
/// `sweep_marginal`, PNG and SVG, committed as a set.
pub fn write_sweep_figures(report: &SweepReport, dir: &Path) -> Result<Vec<FigureInfo>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let made = sweep_figures(report, dir)?;
    commit_all(stage_figures(&made)?)?;
    Ok(made.into_iter().map(|m| m.info).collect())
}

/// What `lapmcap report --sweep SWEEP.json` (without a LAP) wrote.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReportWritten {
    /// The sweep document drawn.
    pub sweep: PathBuf,
    pub index: PathBuf,
    pub figures: Vec<FigureInfo>,
    /// Points in the table, and how many of them failed.
    pub points: usize,
    pub failed: usize,
}

/// Draws the sweep read from `sweep_json` into `dir`: its figures as PNG and SVG and an
/// `index.html` with them and the table of its points, committed as a set.
pub fn write_sweep_report(sweep_json: &Path, dir: &Path) -> Result<SweepReportWritten> {
    let report = read_sweep_json(sweep_json)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let made = sweep_figures(&report, dir)?;
    let index = dir.join("index.html");
    let page = super::html::sweep_page(&report, sweep_json, &made);
    let mut staged = stage_figures(&made)?;
    staged.push(
        stage(&index, |f| {
            f.write_all(page.as_bytes())
                .map_err(|e| Error::io(&index, e))
        })?
        .0,
    );
    commit_all(staged)?;
    Ok(SweepReportWritten {
        sweep: sweep_json.to_path_buf(),
        index,
        figures: made.into_iter().map(|m| m.info).collect(),
        points: report.points.len(),
        failed: report.failed(),
    })
}
