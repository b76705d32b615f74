//! `lapmcap._lapmcap`, the native half of the Python package `lapmcap` (pyo3, abi3):
//! `study` (one session: its lap rows as in the batch's table, the studied lap's
//! distance-grid table and summary, and its outputs on request), `batch` (a list of
//! paths as a batch dataset), `read_manifest` (a batch manifest's entries, parsed by the
//! CLI's parser, for engines that fan a season out themselves), `solve` (Problem 1 or 3
//! on a curvature profile). Tables
//! cross as Parquet bytes, which the Python side reads with polars. The GIL is released
//! while lapmcap works (and re-taken between laps to honour Ctrl-C); every lapmcap error
//! raises `LapmcapError(message, exit_code)` with the CLI's exit-code class, and a panic
//! becomes one too (exit class 1), never a `PanicException`.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::Duration;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use lapmcap::batch::{self, BatchOptions, LapRow, SegmentRow, SessionKey, SessionOutputs, Shard};
use lapmcap::ingest::ChannelMap;
use lapmcap::lap::TableOptions;
use lapmcap::outputs::{OutputEncoding, OutputOptions};
use lapmcap::study::{Input, LapChoice, NoProgress, SessionRead, Study, StudyOptions};
use lapmcap::vehicle::identify::IdentifyOptions;
use lapmcap::vehicle::Vehicle;
use lapmcap::Error;

create_exception!(
    _lapmcap,
    LapmcapError,
    PyException,
    "A lapmcap error: args are (message, exit_code), the CLI's exit-code class (1 a check or refusal, 2 bad input, 3 a solver failure)."
);

fn raise(e: Error) -> PyErr {
    LapmcapError::new_err((e.to_string().replace('\n', " "), e.exit_code()))
}

/// Runs `f` without the GIL; a panic becomes a `LapmcapError` of class 1.
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> lapmcap::Result<T> + Send) -> PyResult<T> {
    let r = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(raise(e)),
        Err(p) => Err(panic_error(p)),
    }
}

/// A caught panic as a LapmcapError of class 1.
fn panic_error(p: Box<dyn std::any::Any + Send>) -> PyErr {
    let what = p
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".to_string());
    LapmcapError::new_err((format!("internal error (please report): {what}"), 1))
}

/// The study options of the keyword arguments.
fn options(
    vehicle: Option<PathBuf>,
    map: Option<PathBuf>,
    ds: Option<f64>,
    accept_warnings: bool,
    identify_vehicle: bool,
) -> lapmcap::Result<StudyOptions> {
    let mut o = StudyOptions {
        accept_warnings,
        ..StudyOptions::default()
    };
    if let Some(v) = vehicle {
        o.vehicle = Vehicle::from_file(&v)?;
    }
    if let Some(m) = map {
        o.map = Some((ChannelMap::from_file(&m)?, m.display().to_string()));
    }
    if let Some(ds) = ds {
        o.table = TableOptions {
            ds,
            ..TableOptions::default()
        };
    }
    if identify_vehicle {
        o.identify = Some(IdentifyOptions::default());
    }
    Ok(o)
}

/// One session studied: the lap rows, the chosen lap's study and the input (for `write`).
#[pyclass(module = "lapmcap._lapmcap", frozen)]
struct NativeStudy {
    input: Input,
    study: Study,
    laps: Vec<u8>,
    segments: Vec<u8>,
}

#[pymethods]
impl NativeStudy {
    /// The session's lap rows (Parquet bytes), as in the batch's laps table.
    fn laps_parquet<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.laps)
    }

    /// The studied laps' segment rows (Parquet bytes).
    fn segments_parquet<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.segments)
    }

    /// The studied lap's distance-grid table (Parquet bytes).
    fn table_parquet<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let df = self.study.table.to_dataframe().map_err(raise)?;
        let bytes = batch::rows::parquet_bytes(df).map_err(raise)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// The summary document of the studied lap (JSON text, as `<stem>.summary.json`).
    fn summary_json(&self) -> PyResult<String> {
        serde_json::to_string(&lapmcap::outputs::summary::summary(&self.study))
            .map_err(|e| LapmcapError::new_err((e.to_string(), 2)))
    }

    /// The studied lap's number.
    #[getter]
    fn lap(&self) -> i64 {
        self.study.lap.number
    }

    /// Writes the outputs of `ingest` (MCAP, recording, summary) into `out_dir`.
    fn write(&self, py: Python<'_>, out_dir: PathBuf) -> PyResult<Vec<PathBuf>> {
        detached(py, || {
            std::fs::create_dir_all(&out_dir).map_err(|e| Error::io(&out_dir, e))?;
            let oo = OutputOptions {
                out_dir: Some(out_dir.clone()),
                encoding: OutputEncoding::Protobuf,
                ..OutputOptions::default()
            };
            lapmcap::outputs::prepare(&self.input.path, &oo)?;
            Ok(lapmcap::outputs::write_all(&self.study, &self.input, &oo)?.outputs)
        })
    }
}

/// Studies a session: lap `lap` (default: the fastest complete lap), or every complete
/// lap with `all_laps`. Laps are studied one at a time with the GIL released, and
/// Ctrl-C is honoured between them.
#[pyfunction]
#[pyo3(signature = (path, lap=None, vehicle=None, map=None, ds=None, accept_warnings=false, identify_vehicle=false, all_laps=false))]
#[allow(clippy::too_many_arguments)]
fn study(
    py: Python<'_>,
    path: PathBuf,
    lap: Option<i64>,
    vehicle: Option<PathBuf>,
    map: Option<PathBuf>,
    ds: Option<f64>,
    accept_warnings: bool,
    identify_vehicle: bool,
    all_laps: bool,
) -> PyResult<NativeStudy> {
    let (opts, input, read) = detached(py, || {
        let opts = options(vehicle, map, ds, accept_warnings, identify_vehicle)?;
        let input = Input::open(&path)?;
        let read = SessionRead::read(&input, &opts, &NoProgress)?;
        Ok((opts, input, read))
    })?;
    let chosen = detached(py, || read.lap_numbers(LapChoice::One(lap)).map(|v| v[0]))?;
    let numbers = if all_laps {
        detached(py, || read.lap_numbers(LapChoice::All))?
    } else {
        vec![chosen]
    };
    let mut studies: Vec<(i64, lapmcap::Result<Study>)> = Vec::new();
    for n in numbers {
        // Between laps: a pending Ctrl-C raises KeyboardInterrupt here.
        py.check_signals()?;
        let s = py.detach(|| {
            catch_unwind(AssertUnwindSafe(|| {
                read.study(&input, Some(n), &opts, &NoProgress)
            }))
        });
        let s = s.unwrap_or_else(|_| Err(Error::Check(format!("internal error studying lap {n}"))));
        studies.push((n, s));
    }
    let mut rows = Vec::new();
    let mut ok: Vec<&Study> = Vec::new();
    for l in &read.session.laps {
        match studies.iter().find(|(n, _)| *n == l.number) {
            Some((_, Ok(s))) => {
                rows.push(LapRow::studied(s));
                ok.push(s);
            }
            Some((_, Err(e))) => {
                rows.push(LapRow::unstudied(l, Some(e.to_string().replace('\n', " "))))
            }
            None => rows.push(LapRow::unstudied(l, None)),
        }
    }
    let (event, session) = batch::session_names(&path, Some(input.bytes()));
    let key = SessionKey {
        session_id: format!("{event}/{session}"),
        event,
        session,
        input: path.display().to_string(),
        input_hash: None,
        options_hash: batch::options_hash(&opts),
    };
    let segs: Vec<SegmentRow> = ok.iter().flat_map(|s| SegmentRow::of(s)).collect();
    let study = match studies.into_iter().find(|(n, _)| *n == chosen) {
        Some((_, Ok(s))) => s,
        Some((_, Err(e))) => return Err(raise(e)),
        None => {
            return Err(LapmcapError::new_err((
                format!("lap {chosen} was not studied"),
                1,
            )))
        }
    };
    let laps = batch::rows::laps_frame(&key, &rows)
        .and_then(batch::rows::parquet_bytes)
        .map_err(raise)?;
    let segments = batch::rows::segments_frame(&key, &segs)
        .and_then(batch::rows::parquet_bytes)
        .map_err(raise)?;
    Ok(NativeStudy {
        input,
        study,
        laps,
        segments,
    })
}

/// Studies `paths` (each a path, or a (path, map) pair given as two lists) into the batch
/// dataset `out`; returns the batch report as JSON text.
#[pyfunction]
#[pyo3(signature = (paths, out, maps=None, vehicle=None, ds=None, shard=None, force=false, outputs="none"))]
#[allow(clippy::too_many_arguments)]
fn batch_run(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    out: PathBuf,
    maps: Option<Vec<Option<PathBuf>>>,
    vehicle: Option<PathBuf>,
    ds: Option<f64>,
    shard: Option<String>,
    force: bool,
    outputs: &str,
) -> PyResult<String> {
    let outputs: SessionOutputs = outputs
        .parse()
        .map_err(|e: String| LapmcapError::new_err((e, 2)))?;
    let cancel = Arc::new(AtomicBool::new(false));
    let (entries, opts) = detached(py, || {
        let shard = match shard {
            Some(s) => Shard::parse(&s)?,
            None => Shard::default(),
        };
        let entries: Vec<batch::Entry> = paths
            .iter()
            .enumerate()
            .map(|(i, p)| batch::Entry {
                line: i + 1,
                index: i,
                path: p.clone(),
                map: maps.as_ref().and_then(|m| m.get(i).cloned().flatten()),
            })
            .collect();
        let opts = BatchOptions {
            study: options(vehicle, None, ds, false, false)?,
            out_dir: out.clone(),
            shard,
            force,
            outputs,
            encoding: OutputEncoding::Protobuf,
            cancel: Some(cancel.clone()),
        };
        Ok((entries, opts))
    })?;
    // The batch runs on a thread of its own while this one waits without the GIL and
    // looks for a pending signal every 50 ms: on Ctrl-C the batch is told to stop
    // between laps (sessions not finished write nothing), and KeyboardInterrupt is raised
    // once it has.
    let (tx, rx) = std::sync::mpsc::channel();
    let rx = std::sync::Mutex::new(rx);
    std::thread::scope(|scope| {
        scope.spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(|| {
                batch::run_entries(&entries, Path::new("<python>"), &opts, &NoProgress)
            }));
            let _ = tx.send(r);
        });
        let wait = |t: Option<Duration>| {
            py.detach(|| {
                let rx = rx.lock().unwrap_or_else(|p| p.into_inner());
                match t {
                    Some(t) => rx
                        .recv_timeout(t)
                        .map_err(|e| matches!(e, RecvTimeoutError::Timeout)),
                    None => rx.recv().map_err(|_| false),
                }
            })
        };
        loop {
            match wait(Some(Duration::from_millis(50))) {
                Ok(Ok(Ok(r))) => {
                    return serde_json::to_string(&r)
                        .map_err(|e| raise(Error::output(&out, e.to_string())))
                }
                Ok(Ok(Err(e))) => return Err(raise(e)),
                Ok(Err(p)) => return Err(panic_error(p)),
                Err(false) => {
                    return Err(LapmcapError::new_err((
                        "internal error (please report): the batch ended without a result",
                        1,
                    )))
                }
                Err(true) => {
                    if let Err(interrupt) = py.check_signals() {
                        cancel.store(true, Ordering::Relaxed);
                        let _ = wait(None);
                        return Err(interrupt);
                    }
                }
            }
        }
    })
}

/// The entries of the batch manifest at `path`, parsed as `lapmcap batch --manifest`
/// parses it (comments, the TAB map column, paths relative to the manifest's
/// directory): a list of (line, path, map or None).
#[pyfunction]
fn read_manifest(
    py: Python<'_>,
    path: PathBuf,
) -> PyResult<Vec<(usize, PathBuf, Option<PathBuf>)>> {
    detached(py, || {
        Ok(batch::read_manifest(&path)?
            .into_iter()
            .map(|e| (e.line, e.path, e.map))
            .collect())
    })
}

/// Problem 1 or 3 on a curvature profile; returns the solution as JSON text (as
/// `lapmcap solve`).
#[pyfunction]
#[pyo3(signature = (curvature, envelope, problem="p1", ds=5.0, vehicle=None, kappa=1.0))]
fn solve(
    py: Python<'_>,
    curvature: PathBuf,
    envelope: PathBuf,
    problem: &str,
    ds: f64,
    vehicle: Option<PathBuf>,
    kappa: f64,
) -> PyResult<String> {
    let problem = problem
        .parse()
        .map_err(|e: String| LapmcapError::new_err((e, 2)))?;
    detached(py, || {
        let req = lapmcap::study::SolveRequest {
            curvature: curvature.clone(),
            ds,
            vehicle: match &vehicle {
                Some(v) => Vehicle::from_file(v)?,
                None => Vehicle::f1_hybrid(),
            },
            envelope,
            problem,
            kappa,
        };
        let sol = lapmcap::study::solve_profile(&req)?;
        serde_json::to_string(&sol).map_err(|e| Error::output(&curvature, e.to_string()))
    })
}

/// Sizes the rayon pool and polars' pool from `LAPMCAP_THREADS` (else rayon's default:
/// `RAYON_NUM_THREADS` or the CPUs the process may use, which an engine's CPU allotment
/// sets).
fn threads() {
    if let Some(n) = std::env::var("LAPMCAP_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
    {
        if std::env::var_os("POLARS_MAX_THREADS").is_none() {
            std::env::set_var("POLARS_MAX_THREADS", n.to_string());
        }
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
}

/// The sizes of the Rust thread pools this process uses: `rayon` (studies, batches,
/// sweeps) and `polars` (the Parquet tables), as `LAPMCAP_THREADS` sets them.
#[pyfunction(name = "threads")]
fn pool_sizes() -> Vec<(String, usize)> {
    vec![
        ("rayon".to_string(), rayon::current_num_threads()),
        (
            "polars".to_string(),
            polars_core::runtime::THREAD_POOL.current_num_threads(),
        ),
    ]
}

#[pymodule]
fn _lapmcap(m: &Bound<'_, PyModule>) -> PyResult<()> {
    threads();
    m.add("LapmcapError", m.py().get_type::<LapmcapError>())?;
    m.add_class::<NativeStudy>()?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(batch_run, m)?)?;
    m.add_function(wrap_pyfunction!(read_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(pool_sizes, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
