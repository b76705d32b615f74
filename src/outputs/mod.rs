//! The outputs of `ingest` (DESIGN.md, "Data contracts"), each a function of one
//! [`Study`]: `<stem>.lapmcap.mcap` (the input copied record for record plus lapmcap's
//! channels, [`mcap`]), `<stem>.rrd` (a Rerun recording, [`rrd`]) and
//! `<stem>.summary.json` ([`summary`]); optionally the lap table (Parquet/CSV) and the
//! fit evidence tables. Every file is written atomically ([`crate::atomic`]). [`ingest`]
//! is `lapmcap ingest`: a study of one input and all its outputs.

pub mod mcap;
pub mod rrd;
pub mod summary;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::envelope::{fit_evidence, EvidenceOptions};
use crate::error::{Error, Result};
pub use crate::schema::OutputEncoding;
use crate::study::{Input, Progress, Stopwatch, Study, StudyOptions};

/// Where and how `ingest` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputOptions {
    /// Directory of the outputs; `None`: beside the input.
    pub out_dir: Option<PathBuf>,
    /// Encoding of lapmcap's channels in `<stem>.lapmcap.mcap`.
    pub encoding: OutputEncoding,
    /// Also write the distance-domain table here (`.parquet` or `.csv`).
    pub export_table: Option<PathBuf>,
    /// Also write the fit evidence tables (CSV) into this directory.
    pub export_evidence: Option<PathBuf>,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            out_dir: None,
            encoding: OutputEncoding::Protobuf,
            export_table: None,
            export_evidence: None,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Written {
    /// The three outputs: MCAP, recording, summary.
    pub outputs: Vec<PathBuf>,
    /// The exported lap table, if asked for.
    pub table: Option<PathBuf>,
    /// The fit evidence tables, if asked for.
    pub evidence: Vec<PathBuf>,
    /// Wall time of each write [s].
    #[serde(skip)]
    pub timings: Vec<(String, f64)>,
}

/// Writes every output of `study`; `input` is the study's input (copied into the MCAP).
pub fn write_all(study: &Study, input: &Input, opts: &OutputOptions) -> Result<Written> {
    let mut clock = Stopwatch::default();
    let mut w = Written::default();
    if let Some(p) = &opts.export_table {
        study.table.export(p)?;
        w.table = Some(p.clone());
        clock.lap("export table");
    }
    if let Some(dir) = &opts.export_evidence {
        let ev = fit_evidence(
            &study.envelope.envelope,
            &study.table.gl_samples,
            &EvidenceOptions::default(),
        );
        w.evidence = ev.write_csv(dir, &input.stem())?;
        clock.lap("evidence");
    }
    let out = |ext: &str| output_path(&study.input, opts.out_dir.as_deref(), ext);
    let (mcap_out, rrd_out, summary_out) =
        (out("lapmcap.mcap")?, out("rrd")?, out("summary.json")?);
    mcap::write_lapmcap(&mcap_out, input.bytes(), study, opts.encoding)?;
    clock.lap("write mcap");
    rrd::write_rrd(&rrd_out, study)?;
    clock.lap("write rrd");
    summary::write_summary(&summary_out, &summary::summary(study))?;
    clock.lap("write summary");
    w.outputs = vec![mcap_out, rrd_out, summary_out];
    w.timings = clock.stages;
    Ok(w)
}

/// `<dir>/<stem>.<ext>` for `input`: `dir` is `out_dir` or the input's directory. Refuses
/// a path that would be the input itself (outputs never overwrite the input).
pub fn output_path(input: &Path, out_dir: Option<&Path>, ext: &str) -> Result<PathBuf> {
    let stem = input
        .file_stem()
        .ok_or_else(|| Error::input(input, "output", "the input has no file name"))?;
    let dir = match out_dir {
        Some(d) => d.to_path_buf(),
        None => input.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let mut name = stem.to_os_string();
    name.push(".");
    name.push(ext);
    let out = dir.join(name);
    let same = match (std::fs::canonicalize(input), std::fs::canonicalize(&out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(Error::input(
            input,
            "output",
            format!("the output {} would overwrite the input", out.display()),
        ));
    }
    Ok(out)
}

/// A study with the outputs `ingest` wrote.
#[derive(Debug, Clone)]
pub struct Ingested {
    pub study: Study,
    /// Every file written, in order.
    pub outputs: Written,
}

/// `lapmcap ingest`: studies `path` and writes its outputs.
pub fn ingest(
    path: &Path,
    opts: &StudyOptions,
    out: &OutputOptions,
    progress: &dyn Progress,
) -> Result<Ingested> {
    let input = Input::open(path)?;
    let mut study = Study::run(&input, opts, progress)?;
    let written = write_all(&study, &input, out)?;
    study.timings.stages.extend(written.timings.iter().cloned());
    Ok(Ingested {
        study,
        outputs: written,
    })
}
