//! The outputs of `ingest` (DESIGN.md, "Data contracts"), each a function of one
//! [`Study`]: `<stem>.lapmcap.mcap` (the input copied record for record plus lapmcap's
//! channels, [`mcap`]), `<stem>.rrd` (a Rerun recording, [`rrd`]) and
//! `<stem>.summary.json` ([`summary`]); optionally the lap table (Parquet/CSV) and the
//! fit evidence tables. The outputs of one run replace the previous ones as one set
//! ([`crate::atomic::replace_set`]); the directory is checked before the work starts
//! ([`prepare`]). [`ingest`] is `lapmcap ingest`: a study of one input and all its outputs.

pub mod mcap;
pub mod rrd;
pub mod summary;

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::atomic;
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

/// The paths of the three outputs of `input`: MCAP, recording, summary.
pub fn output_paths(input: &Path, opts: &OutputOptions) -> Result<[PathBuf; 3]> {
    let out = |ext: &str| output_path(input, opts.out_dir.as_deref(), ext);
    Ok([out("lapmcap.mcap")?, out("rrd")?, out("summary.json")?])
}

/// Before any work: the outputs of `input` can be written where `opts` puts them (a
/// read-only or full directory fails now, not after the solve), and hidden temporaries
/// of a killed earlier run are removed.
pub fn prepare(input: &Path, opts: &OutputOptions) -> Result<()> {
    let mut paths = output_paths(input, opts)?.to_vec();
    paths.extend(opts.export_table.iter().cloned());
    if let Some(dir) = &opts.export_evidence {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        paths.push(dir.join(format!(
            "{}.gg_classes.csv",
            input.file_stem().unwrap_or_default().to_string_lossy()
        )));
    }
    atomic::check_writable(&paths)
}

/// Writes every output of `study` as one set; `input` is the study's input (copied into
/// the MCAP). Every file is built complete and unnamed first; then the previous set is
/// replaced by the new one ([`atomic::replace_set`]: the summary, the set's marker,
/// removed first and renamed last), so a failure at any point (a full disk, a read-only
/// directory, an encoding error) leaves the previous set as it was, and a reader never
/// sees files of two runs side by side.
pub fn write_all(study: &Study, input: &Input, opts: &OutputOptions) -> Result<Written> {
    let mut clock = Stopwatch::default();
    let mut w = Written::default();
    let mut staged = Vec::new();
    if let Some(p) = &opts.export_table {
        staged.push(study.table.stage_export(p)?);
        w.table = Some(p.clone());
        clock.lap("export table");
    }
    if let Some(dir) = &opts.export_evidence {
        let ev = fit_evidence(
            &study.envelope.envelope,
            &study.table.gl_samples,
            &EvidenceOptions::default(),
        );
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        for (path, text) in ev.csv_files(dir, &input.stem())? {
            let (s, ()) = atomic::stage(&path, |f| {
                f.write_all(text.as_bytes())
                    .map_err(|e| Error::io(&path, e))
            })?;
            staged.push(s);
            w.evidence.push(path);
        }
        clock.lap("evidence");
    }
    let [mcap_out, rrd_out, summary_out] = output_paths(&study.input, opts)?;
    staged.push(mcap::stage_lapmcap(&mcap_out, input.bytes(), study, opts.encoding)?.0);
    clock.lap("write mcap");
    staged.push(rrd::stage_rrd(&rrd_out, study)?);
    clock.lap("write rrd");
    // The marker of the set: last.
    staged.push(summary::stage_summary(
        &summary_out,
        &summary::summary(study),
    )?);
    clock.lap("write summary");
    atomic::replace_set(staged)?;
    clock.lap("replace outputs");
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
    prepare(path, out)?;
    let mut study = Study::run(&input, opts, progress)?;
    let written = write_all(&study, &input, out)?;
    study.timings.stages.extend(written.timings.iter().cloned());
    Ok(Ingested {
        study,
        outputs: written,
    })
}
