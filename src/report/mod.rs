//! `lapmcap report`: a study drawn for people — a self-contained `index.html` (inline CSS,
//! the figures inlined as PNG data, no network resource) beside every figure as PNG and
//! SVG, written into one directory as a set (staged, then committed together). The
//! figures ([`figures`]) follow the paper's Figs. 7, 8, 9, 11 and 14 plus a track map;
//! [`plot`] renders them, [`html`] writes the page with the per-segment table; [`sweep`]
//! draws the figures of `lapmcap sweep` (the front and the marginal values) and the
//! report of a sweep's document (`report --sweep`, alone or after a lap's report), [`plan`]
//! the plan of `lapmcap plan` lap by lap and the report of a plan's document
//! (`report --plan`, alone, with a sweep's or after a lap's report).

pub mod figures;
pub mod html;
pub mod plan;
pub mod plot;
pub mod sweep;

use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::atomic::{commit_all, stage};
use crate::envelope::{fit_evidence, EvidenceOptions};
use crate::error::{Error, Result};
use crate::study::{self, Input, Progress, Study, StudyOptions};
use figures::{EnergyFigure, GgFigure, LimitsFigure, RelaxationFigure, SpeedFigure, TrackFigure};
use plot::{render, Rendered};

/// One figure of the report.
#[derive(Debug, Clone, Serialize)]
pub struct FigureInfo {
    /// File stem: `<name>.png`, `<name>.svg`.
    pub name: String,
    pub title: String,
    /// What the figure shows, one sentence.
    pub caption: String,
    pub width: u32,
    pub height: u32,
    pub png: PathBuf,
    pub svg: PathBuf,
}

/// What `report` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct ReportWritten {
    pub input: PathBuf,
    pub lap: i64,
    pub index: PathBuf,
    pub figures: Vec<FigureInfo>,
    /// Figures left out, and why (e.g. no x/y for the track map).
    pub skipped: Vec<String>,
    /// The sweep document drawn into the report too (`report LAP --sweep SWEEP.json`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<PathBuf>,
    /// The plan document drawn into the report too (`report LAP --plan PLAN.json`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan: Option<PathBuf>,
}

/// A rendered figure before it is written.
pub struct Made {
    pub info: FigureInfo,
    pub rendered: Rendered,
}

fn make(
    dir: &Path,
    name: &str,
    title: &str,
    caption: &str,
    size: (u32, u32),
    fig: &impl plot::Draw,
) -> Result<Made> {
    let rendered = render(name, fig, size)?;
    Ok(Made {
        info: FigureInfo {
            name: name.into(),
            title: title.into(),
            caption: caption.into(),
            width: size.0,
            height: size.1,
            png: dir.join(format!("{name}.png")),
            svg: dir.join(format!("{name}.svg")),
        },
        rendered,
    })
}

/// Draws every figure of a solved study.
pub fn figures(study: &Study, dir: &Path) -> Result<(Vec<Made>, Vec<String>)> {
    let opt = study.optimal.as_ref().ok_or_else(|| {
        Error::Usage("report needs the optimal laps: the study was not solved".into())
    })?;
    let ev = fit_evidence(
        &study.envelope.envelope,
        &study.table.gl_samples,
        &EvidenceOptions::default(),
    );
    let mut out = vec![
        make(dir, "speed", "Speed, Δv and cumulative ΔT over distance (paper Fig. 9)",
            "Measured speed against the Problem 1 and Problem 3 optima, their difference Δv and the cumulative time difference ΔT along the lap; grip-limited stretches of the measured lap are shaded.",
            (1200, 860), &SpeedFigure { study, opt })?,
        make(dir, "gg", "g-g diagram per velocity class (paper Fig. 7)",
            "The grip-limited samples of each velocity class with the fitted envelope's half-ellipses at the class's lower edge, centre and upper edge.",
            (1200, 760), &GgFigure { evidence: &ev })?,
        make(dir, "limits", "Envelope half-axes against speed (paper Fig. 8)",
            "a_lat,max(v), r⁺·a_lat,max(v) and −r⁻·a_lat,max(v) of the fitted envelope with every grip-limited sample's |a_lat| and a_p.",
            (1200, 560), &LimitsFigure { evidence: &ev })?,
        make(dir, "relaxations", "Relaxations at the optimum (paper Fig. 11)",
            "Every node of both optima lies on the equality line of the relaxed constraints λ·v ≥ 1 and E ≥ v²/2, so the relaxations are tight.",
            (1200, 520), &RelaxationFigure { opt })?,
        make(dir, "energy", "Energy management, Problem 1 against Problem 3 (paper Fig. 14)",
            "Engine, MGU-K and MGU-H power and the battery and fuel energy along the lap for both optima (the simple power unit shows engine and friction-brake power only).",
            (1200, 1060), &EnergyFigure { study, opt })?,
    ];
    let mut skipped = Vec::new();
    match (&study.table.x_m, &study.table.y_m, &study.deltas.p1) {
        (Some(x), Some(y), Some(d)) => out.push(make(dir, "track", "Track map coloured by Δv",
            "The measured path with each stretch coloured by v_P1 − v_measured: red where Problem 1 is faster, blue where it is slower.",
            (1000, 860), &TrackFigure { x, y, dv: &d.dv })?),
        _ => skipped.push("track map: the lap has no x/y position".to_string()),
    }
    Ok((out, skipped))
}

/// Draws `study` into `dir`: every figure as PNG and SVG and `index.html`, committed as a set.
pub fn write_report(study: &Study, dir: &Path) -> Result<ReportWritten> {
    write_report_with(study, None, dir)
}

/// [`write_report`], with the section of a sweep (`sweep`: its document and where it was
/// read from) after the lap's.
pub fn write_report_with(
    study: &Study,
    sweep: Option<(&study::SweepReport, &Path)>,
    dir: &Path,
) -> Result<ReportWritten> {
    write_report_with_documents(study, sweep, None, dir)
}

/// [`write_report`], with the sections of a sweep and of a plan (each: its document and
/// where it was read from) after the lap's, in that order.
pub fn write_report_with_documents(
    study: &Study,
    sweep: Option<(&study::SweepReport, &Path)>,
    plan: Option<(&study::PlanDocument, &Path)>,
    dir: &Path,
) -> Result<ReportWritten> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let (mut made, skipped) = figures(study, dir)?;
    let index = dir.join("index.html");
    let mut page = html::page(study, &made, &skipped);
    if let Some((r, _)) = sweep {
        let extra = sweep::sweep_figures(r, dir)?;
        html::append_section(&mut page, &html::sweep_section(r, &extra));
        made.extend(extra);
    }
    if let Some((d, _)) = plan {
        let extra = plan::plan_figures(d, dir)?;
        html::append_plan_section(&mut page, &html::plan_section(d, &extra));
        made.extend(extra);
    }
    let mut staged = Vec::new();
    let bytes = |path: &Path, b: &[u8]| {
        stage(path, |f| f.write_all(b).map_err(|e| Error::io(path, e))).map(|s| s.0)
    };
    for m in &made {
        staged.push(bytes(&m.info.png, &m.rendered.png)?);
        staged.push(bytes(&m.info.svg, m.rendered.svg.as_bytes())?);
    }
    staged.push(bytes(&index, page.as_bytes())?);
    commit_all(staged)?;
    Ok(ReportWritten {
        input: study.input.clone(),
        lap: study.lap.number,
        index,
        figures: made.into_iter().map(|m| m.info).collect(),
        skipped,
        sweep: sweep.map(|(_, p)| p.to_path_buf()),
        plan: plan.map(|(_, p)| p.to_path_buf()),
    })
}

/// `lapmcap report`: studies `path` and draws it into `dir`.
pub fn report(
    path: &Path,
    opts: &StudyOptions,
    dir: &Path,
    progress: &dyn Progress,
) -> Result<ReportWritten> {
    let input = Input::open(path)?;
    let study = Study::run(
        &input,
        &StudyOptions {
            solve: true,
            ..opts.clone()
        },
        progress,
    )?;
    write_report(&study, dir)
}

/// `lapmcap report LAP --sweep SWEEP.json`: the sweep document read (and refused before
/// the study when it is bad), `path` studied, both drawn into `dir`.
pub fn report_with_sweep(
    path: &Path,
    opts: &StudyOptions,
    sweep_json: &Path,
    dir: &Path,
    progress: &dyn Progress,
) -> Result<ReportWritten> {
    let sweep = study::read_sweep_json(sweep_json)?;
    let input = Input::open(path)?;
    let study = Study::run(
        &input,
        &StudyOptions {
            solve: true,
            ..opts.clone()
        },
        progress,
    )?;
    write_report_with(&study, Some((&sweep, sweep_json)), dir)
}

/// `lapmcap report LAP [--sweep SWEEP.json] [--plan PLAN.json]`: the documents read (and
/// refused before the study when one is bad), `path` studied, all drawn into `dir`.
pub fn report_with_documents(
    path: &Path,
    opts: &StudyOptions,
    sweep_json: Option<&Path>,
    plan_json: Option<&Path>,
    dir: &Path,
    progress: &dyn Progress,
) -> Result<ReportWritten> {
    let sweep = sweep_json.map(study::read_sweep_json).transpose()?;
    let plan = plan_json.map(study::read_plan_json).transpose()?;
    let input = Input::open(path)?;
    let study = Study::run(
        &input,
        &StudyOptions {
            solve: true,
            ..opts.clone()
        },
        progress,
    )?;
    write_report_with_documents(
        &study,
        sweep.as_ref().zip(sweep_json),
        plan.as_ref().zip(plan_json),
        dir,
    )
}
