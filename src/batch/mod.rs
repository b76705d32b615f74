//! `lapmcap batch`: every lap of every session of a manifest studied, as one
//! hive-partitioned Parquet dataset (`DIR/laps/event=E/session=S.parquet`, one row per
//! lap; `DIR/segments/event=E/session=S.parquet`, time lost per segment). Sessions run
//! on the rayon pool (their laps too, so both cores stay busy); a shard of the manifest
//! ([`manifest::Shard`]) lets array jobs (Slurm, Kubernetes Indexed Jobs) split it,
//! each task writing only the files of its own sessions.
//!
//! Idempotent: after a session lands, `DIR/_state/<key>.json` records its input's hash,
//! the options' hash, the lapmcap version, the outputs asked for and the files written;
//! a rerun skips a session whose record matches and whose files exist (`force` redoes
//! it). Each file is written atomically, the record last. A session that cannot be read
//! or has no lap studied becomes an error row naming the file and the reason; the other
//! sessions still land.
//!
//! Names: `event` is the first of the MCAP metadata keys `event`, `venue`, `track` (a
//! logger file's header is such a record), else the name of the file's directory;
//! `session` is the file stem, prefixed by a metadata `session` value when there is one
//! (`Race-sample1`). Both are made safe as path parts (anything but letters, digits,
//! `.`, `_`, `-` becomes `_`; a leading `.` too). When two sessions of one run would
//! share a name, the later gets the first 8 hex digits of its path's hash appended.

pub mod manifest;
pub mod rows;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use manifest::{parse_manifest, read_manifest, Entry, Shard};
pub use rows::{LapRow, SegmentRow, SessionKey};

use crate::atomic;
use crate::error::{Error, Result};
use crate::ingest::ChannelMap;
use crate::outputs::{self, OutputEncoding, OutputOptions};
use crate::study::{Input, LapChoice, NoProgress, Progress, SessionRead, Study, StudyOptions};

/// The version of the batch report (`--json`) and of the `_state` records (semver).
pub const SCHEMA_VERSION: &str = "1.0.0";

/// Which per-session outputs of `ingest` a batch also writes, under
/// `DIR/outputs/<event>/<session>/lap<N>/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SessionOutputs {
    /// The dataset only.
    None,
    /// `<stem>.summary.json` of each studied lap.
    Summary,
    /// The summary, `<stem>.lapmcap.mcap` and `<stem>.rrd` of each studied lap.
    All,
}

impl SessionOutputs {
    /// The names on the command line.
    pub const NAMES: [&'static str; 3] = ["none", "summary", "all"];
}

impl std::fmt::Display for SessionOutputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SessionOutputs::None => "none",
            SessionOutputs::Summary => "summary",
            SessionOutputs::All => "all",
        })
    }
}

impl std::str::FromStr for SessionOutputs {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "none" => Ok(SessionOutputs::None),
            "summary" => Ok(SessionOutputs::Summary),
            "all" => Ok(SessionOutputs::All),
            _ => Err(format!(
                "unknown outputs '{s}' (expected none, summary or all)"
            )),
        }
    }
}

/// Everything a batch needs besides its manifest.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// The study of each session (`map`: the map of lines that name none; `lap` is
    /// ignored: every complete lap is studied).
    pub study: StudyOptions,
    /// The dataset's directory.
    pub out_dir: PathBuf,
    pub shard: Shard,
    /// Study again even when the recorded hashes match.
    pub force: bool,
    pub outputs: SessionOutputs,
    /// Encoding of lapmcap's channels in `<stem>.lapmcap.mcap` (`outputs` all).
    pub encoding: OutputEncoding,
    /// Set (from another thread: the Python binding on Ctrl-C) to stop between laps:
    /// laps not yet started are not studied, a session not finished writes nothing, and
    /// [`run_entries`] returns [`Error::Check`] saying how many sessions landed.
    pub cancel: Option<Arc<AtomicBool>>,
}

impl BatchOptions {
    fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
    }
}

/// What happened to one session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Studied now; its files were written.
    Studied,
    /// Its files were up to date (same input, options, version): nothing written.
    Skipped,
    /// It could not be studied: its error row was written.
    Failed,
    /// Up to date, and it had failed: nothing written, still a failure.
    SkippedFailed,
}

impl Status {
    /// Whether the session is a failure (the exit code says some failed).
    pub fn failed(self) -> bool {
        matches!(self, Status::Failed | Status::SkippedFailed)
    }
}

/// One session of the batch.
#[derive(Debug, Clone, Serialize)]
pub struct SessionOutcome {
    /// The manifest line.
    pub line: usize,
    pub input: PathBuf,
    pub event: String,
    pub session: String,
    pub status: Status,
    /// Why it failed (the error row's text).
    pub error: Option<String>,
    /// Laps of the session, and of those the ones studied.
    pub laps: usize,
    pub laps_studied: usize,
    /// Files written by this run (empty when skipped), relative to the dataset.
    pub written: Vec<PathBuf>,
}

/// What a batch did.
#[derive(Debug, Clone, Serialize)]
pub struct BatchReport {
    pub schema_version: String,
    pub manifest: PathBuf,
    pub out_dir: PathBuf,
    pub shard: Shard,
    /// Entries of the whole manifest, and of this shard.
    pub entries: usize,
    pub shard_entries: usize,
    pub studied: usize,
    pub skipped: usize,
    pub failed: usize,
    /// Laps studied by this run (skipped sessions not counted).
    pub laps_studied: usize,
    pub options_hash: String,
    pub sessions: Vec<SessionOutcome>,
    /// Wall time of the run [s].
    pub wall_s: f64,
}

impl BatchReport {
    /// Whether any session of this shard failed.
    pub fn any_failed(&self) -> bool {
        self.failed > 0
    }
}

/// The record of a landed session (`DIR/_state/<key>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    schema_version: String,
    input: String,
    input_hash: Option<String>,
    options_hash: String,
    lapmcap_version: String,
    outputs: SessionOutputs,
    status: Status,
    error: Option<String>,
    event: String,
    session: String,
    laps: usize,
    laps_studied: usize,
    /// Relative to the dataset.
    files: Vec<PathBuf>,
}

fn hex(h: blake3::Hash) -> String {
    h.to_hex().to_string()
}

/// The hash of the study options of a session (its map included) and of the record-size
/// limit: any change of them studies the session again.
pub fn options_hash(opts: &StudyOptions) -> String {
    let text = format!(
        "{opts:?}\nmax_record_size={}",
        crate::ingest::records::max_record_size()
    );
    hex(blake3::hash(text.as_bytes()))
}

/// BLAKE3 of a file's bytes, mapped read-only.
fn file_hash(path: &Path) -> Result<String> {
    let data = crate::ingest::reader::map_file(path)?;
    Ok(hex(blake3::hash(&data)))
}

/// A name safe as one path part of the dataset.
fn safe(s: &str) -> String {
    let mut o: String = s
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if o.starts_with('.') {
        o.replace_range(..1, "_");
    }
    if o.is_empty() {
        o.push_str("unknown");
    }
    o
}

/// The file's metadata records (from the summary section; none without one).
fn metadata(bytes: &[u8]) -> Vec<BTreeMap<String, String>> {
    let Ok(Some(summary)) = mcap::read::Summary::read(bytes) else {
        return Vec::new();
    };
    summary
        .metadata_indexes
        .iter()
        .filter_map(|i| mcap::read::metadata(bytes, i).ok())
        .map(|m| m.metadata)
        .collect()
}

/// `(event, session)` of a file, by the rule of the module's documentation; `bytes` are
/// its MCAP bytes when it could be opened.
pub fn session_names(path: &Path, bytes: Option<&[u8]>) -> (String, String) {
    let records = bytes.map(metadata).unwrap_or_default();
    let find = |keys: &[&str]| {
        keys.iter().find_map(|k| {
            records
                .iter()
                .find_map(|r| r.get(*k).filter(|v| !v.trim().is_empty()).cloned())
        })
    };
    let event = find(&["event", "venue", "track"]).unwrap_or_else(|| {
        path.parent()
            .and_then(Path::file_name)
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let session = match find(&["session"]) {
        Some(s) => format!("{}-{}", safe(&s), safe(&stem)),
        None => safe(&stem),
    };
    (safe(&event), session)
}

fn state_path(out: &Path, input: &Path) -> PathBuf {
    let key = hex(blake3::hash(input.as_os_str().as_encoded_bytes()));
    out.join("_state").join(format!("{}.json", &key[..32]))
}

fn read_state(path: &Path) -> Option<State> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// The manifest line's study options: its own map when it names one.
fn entry_options(e: &Entry, base: &StudyOptions) -> Result<StudyOptions> {
    let mut o = base.clone();
    o.lap = None;
    if let Some(m) = &e.map {
        o.map = Some((ChannelMap::from_file(m)?, m.display().to_string()));
    }
    Ok(o)
}

/// Studies every complete lap of `input`: the lap rows (every lap of the session) and
/// the studies that succeeded. `Err`: the session could not be read.
pub fn study_session(input: &Input, opts: &StudyOptions) -> Result<(Vec<LapRow>, Vec<Study>)> {
    Ok(study_session_until(input, opts, &|| false)?.unwrap_or_default())
}

/// [`study_session`], stopped between laps once `stop` says so (then `Ok(None)`).
pub fn study_session_until(
    input: &Input,
    opts: &StudyOptions,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Option<(Vec<LapRow>, Vec<Study>)>> {
    let read = SessionRead::read(input, opts, &NoProgress)?;
    let complete = read.lap_numbers(LapChoice::All).unwrap_or_default();
    let studies: Vec<(i64, Option<Result<Study>>)> = complete
        .par_iter()
        .map(|&n| {
            (
                n,
                (!stop()).then(|| read.study(input, Some(n), opts, &NoProgress)),
            )
        })
        .collect();
    if stop() || studies.iter().any(|(_, s)| s.is_none()) {
        return Ok(None);
    }
    let studies: Vec<(i64, Result<Study>)> = studies
        .into_iter()
        .filter_map(|(n, s)| s.map(|s| (n, s)))
        .collect();
    let mut rows = Vec::new();
    let mut ok = Vec::new();
    for lap in &read.session.laps {
        match studies.iter().find(|(n, _)| *n == lap.number) {
            Some((_, Ok(s))) => {
                rows.push(LapRow::studied(s));
                ok.push(s.clone());
            }
            Some((_, Err(e))) => rows.push(LapRow::unstudied(lap, Some(one_line(e)))),
            None => rows.push(LapRow::unstudied(lap, None)),
        }
    }
    if ok.is_empty() {
        let why = studies
            .iter()
            .find_map(|(_, r)| r.as_ref().err().map(one_line))
            .unwrap_or_else(|| {
                format!(
                    "{}: lap: the session has no complete lap",
                    input.path.display()
                )
            });
        rows.push(LapRow::failed(why));
    }
    Ok(Some((rows, ok)))
}

fn one_line(e: &Error) -> String {
    e.to_string().replace('\n', " ")
}

/// Names already taken in this run: (event, session) → input.
type Claims = Mutex<HashMap<(String, String), PathBuf>>;

/// Runs one session: skipped when its record matches, else studied and written; None
/// when the batch was cancelled before the session finished (nothing written).
fn run_session(
    e: &Entry,
    opts: &BatchOptions,
    base_hash: &str,
    claims: &Claims,
) -> Option<SessionOutcome> {
    if opts.cancelled() {
        return None;
    }
    let out = &opts.out_dir;
    let state_file = state_path(out, &e.path);
    let eopts = entry_options(e, &opts.study);
    let options_hash = match &eopts {
        Ok(o) if e.map.is_some() => options_hash(o),
        _ => base_hash.to_string(),
    };
    let input_hash = file_hash(&e.path).ok();
    if !opts.force {
        if let Some(s) = read_state(&state_file) {
            let fresh = s.schema_version == SCHEMA_VERSION
                && s.input == e.path.display().to_string()
                && s.input_hash == input_hash
                && s.options_hash == options_hash
                && s.lapmcap_version == rows::VERSION
                && s.outputs >= opts.outputs
                && s.files.iter().all(|f| out.join(f).is_file());
            if fresh {
                return Some(SessionOutcome {
                    line: e.line,
                    input: e.path.clone(),
                    event: s.event,
                    session: s.session,
                    status: if s.status.failed() {
                        Status::SkippedFailed
                    } else {
                        Status::Skipped
                    },
                    error: s.error,
                    laps: s.laps,
                    laps_studied: s.laps_studied,
                    written: Vec::new(),
                });
            }
        }
    }
    // Study.
    let opened = eopts.and_then(|o| Input::open(&e.path).map(|i| (o, i)));
    let (event, mut session) = session_names(&e.path, opened.as_ref().ok().map(|(_, i)| i.bytes()));
    {
        let mut c = claims.lock().unwrap_or_else(|p| p.into_inner());
        if c.get(&(event.clone(), session.clone()))
            .is_some_and(|p| p != &e.path)
        {
            let h = hex(blake3::hash(e.path.as_os_str().as_encoded_bytes()));
            session = format!("{session}-{}", &h[..8]);
        }
        c.insert((event.clone(), session.clone()), e.path.clone());
    }
    let studied = opened.and_then(|(o, input)| {
        let Some((rows, studies)) = study_session_until(&input, &o, &|| opts.cancelled())? else {
            return Ok(None);
        };
        let mut files = Vec::new();
        let mut staged = Vec::new();
        if opts.outputs > SessionOutputs::None {
            for s in &studies {
                let dir = out
                    .join("outputs")
                    .join(&event)
                    .join(&session)
                    .join(format!("lap{}", s.lap.number));
                std::fs::create_dir_all(&dir).map_err(|err| Error::io(&dir, err))?;
                let oo = OutputOptions {
                    out_dir: Some(dir.clone()),
                    encoding: opts.encoding,
                    ..OutputOptions::default()
                };
                if opts.outputs == SessionOutputs::All {
                    let w = outputs::write_all(s, &input, &oo)?;
                    files.extend(w.outputs);
                } else {
                    let [_, _, summary] = outputs::output_paths(&input.path, &oo)?;
                    staged.push(outputs::summary::stage_summary(
                        &summary,
                        &outputs::summary::summary(s),
                    )?);
                    files.push(summary);
                }
            }
        }
        Ok(Some((rows, studies, files, staged)))
    });
    let key = SessionKey {
        session_id: format!("{event}/{session}"),
        event: event.clone(),
        session: session.clone(),
        input: e.path.display().to_string(),
        input_hash: input_hash.clone(),
        options_hash: options_hash.clone(),
    };
    let (rows, studies, mut files, mut staged) = match studied {
        Ok(Some(x)) => x,
        Ok(None) => return None,
        Err(err) => (
            vec![LapRow::failed(one_line(&err))],
            Vec::new(),
            Vec::new(),
            Vec::new(),
        ),
    };
    let error = rows
        .iter()
        .find(|r| r.lap.is_none())
        .and_then(|r| r.error.clone());
    let laps = rows.iter().filter(|r| r.lap.is_some()).count();
    let result = (|| -> Result<()> {
        let part = |table: &str| {
            out.join(table)
                .join(format!("event={event}"))
                .join(format!("session={session}.parquet"))
        };
        let laps_file = part("laps");
        staged.push(rows::stage_parquet(
            &laps_file,
            rows::laps_frame(&key, &rows)?,
        )?);
        files.push(laps_file);
        let segs: Vec<SegmentRow> = studies.iter().flat_map(SegmentRow::of).collect();
        if !segs.is_empty() {
            let seg_file = part("segments");
            staged.push(rows::stage_parquet(
                &seg_file,
                rows::segments_frame(&key, &segs)?,
            )?);
            files.push(seg_file);
        }
        atomic::commit_all(std::mem::take(&mut staged))?;
        Ok(())
    })();
    let rel: Vec<PathBuf> = files
        .iter()
        .map(|f| f.strip_prefix(out).unwrap_or(f).to_path_buf())
        .collect();
    let (status, error) = match (result, error) {
        (Err(w), _) => {
            return Some(SessionOutcome {
                line: e.line,
                input: e.path.clone(),
                event,
                session,
                status: Status::Failed,
                error: Some(one_line(&w)),
                laps,
                laps_studied: studies.len(),
                written: Vec::new(),
            })
        }
        (Ok(()), Some(err)) => (Status::Failed, Some(err)),
        (Ok(()), None) => (Status::Studied, None),
    };
    let state = State {
        schema_version: SCHEMA_VERSION.to_string(),
        input: e.path.display().to_string(),
        input_hash,
        options_hash,
        lapmcap_version: rows::VERSION.to_string(),
        outputs: opts.outputs,
        status,
        error: error.clone(),
        event: event.clone(),
        session: session.clone(),
        laps,
        laps_studied: studies.len(),
        files: rel.clone(),
    };
    // Files of an earlier record that this run did not write again (the session's name
    // changed) are removed, so the dataset holds each session once.
    if let Some(old) = read_state(&state_file) {
        for f in old.files.iter().filter(|f| !rel.contains(f)) {
            let _ = std::fs::remove_file(out.join(f));
        }
    }
    let mut written = rel;
    let text = serde_json::to_string_pretty(&state).unwrap_or_default();
    let record = state_file
        .parent()
        .map_or(Ok(()), |d| {
            std::fs::create_dir_all(d).map_err(|err| Error::io(d, err))
        })
        .and_then(|()| atomic::write_bytes_atomic(&state_file, format!("{text}\n").as_bytes()));
    let (status, error) = match record {
        Ok(()) => {
            written.push(
                state_file
                    .strip_prefix(out)
                    .unwrap_or(&state_file)
                    .to_path_buf(),
            );
            (status, error)
        }
        Err(w) => (Status::Failed, Some(one_line(&w))),
    };
    Some(SessionOutcome {
        line: e.line,
        input: e.path.clone(),
        event,
        session,
        status,
        error,
        laps,
        laps_studied: studies.len(),
        written,
    })
}

/// Runs the batch of `manifest` (this shard's entries). `progress` gets
/// ("sessions", done, total). Fails only when the manifest cannot be read or the
/// dataset's directory cannot be made; a session's failure is in its outcome.
pub fn run(manifest: &Path, opts: &BatchOptions, progress: &dyn Progress) -> Result<BatchReport> {
    run_entries(&read_manifest(manifest)?, manifest, opts, progress)
}

/// [`run`] over entries already parsed (`manifest` names them in the report).
pub fn run_entries(
    entries: &[Entry],
    manifest: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Result<BatchReport> {
    let clock = std::time::Instant::now();
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| Error::io(&opts.out_dir, e))?;
    let mine: Vec<&Entry> = entries.iter().filter(|e| opts.shard.takes(e)).collect();
    let base_hash = options_hash(&StudyOptions {
        lap: None,
        ..opts.study.clone()
    });
    let claims = Claims::default();
    let done = AtomicU64::new(0);
    let total = mine.len() as u64;
    progress.update("sessions", 0, total);
    let sessions: Vec<Option<SessionOutcome>> = mine
        .par_iter()
        .map(|e| {
            let o = run_session(e, opts, &base_hash, &claims);
            progress.update("sessions", done.fetch_add(1, Ordering::Relaxed) + 1, total);
            o
        })
        .collect();
    progress.finish("sessions");
    let landed = sessions.iter().flatten().count();
    if landed < sessions.len() {
        return Err(Error::Check(format!(
            "batch interrupted: {landed} of {} sessions landed, the others wrote nothing",
            sessions.len()
        )));
    }
    let sessions: Vec<SessionOutcome> = sessions.into_iter().flatten().collect();
    let count = |f: &dyn Fn(Status) -> bool| sessions.iter().filter(|s| f(s.status)).count();
    Ok(BatchReport {
        schema_version: SCHEMA_VERSION.to_string(),
        manifest: manifest.to_path_buf(),
        out_dir: opts.out_dir.clone(),
        shard: opts.shard,
        entries: entries.len(),
        shard_entries: mine.len(),
        studied: count(&|s| s == Status::Studied),
        skipped: count(&|s| matches!(s, Status::Skipped | Status::SkippedFailed)),
        failed: count(&|s| s.failed()),
        laps_studied: sessions
            .iter()
            .filter(|s| matches!(s.status, Status::Studied | Status::Failed))
            .map(|s| s.laps_studied)
            .sum(),
        options_hash: base_hash,
        sessions,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_from_the_path_made_safe() {
        let (e, s) = session_names(Path::new("/data/Spa 2026/.fp1 run#2.mcap"), None);
        assert_eq!(e, "Spa_2026");
        assert_eq!(s, "_fp1_run_2");
        let (e, s) = session_names(Path::new("x.mcap"), None);
        assert_eq!((e.as_str(), s.as_str()), ("unknown", "x"));
    }

    #[test]
    fn outputs_order_and_names() {
        assert!(SessionOutputs::All > SessionOutputs::Summary);
        assert!(SessionOutputs::Summary > SessionOutputs::None);
        for n in SessionOutputs::NAMES {
            assert_eq!(n.parse::<SessionOutputs>().unwrap().to_string(), n);
        }
        assert!("some".parse::<SessionOutputs>().is_err());
    }
}
