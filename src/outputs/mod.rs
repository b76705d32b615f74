//! The outputs of `ingest` (DESIGN.md, "Data contracts"): `<stem>.lapmcap.mcap` (the input
//! copied record for record plus lapmcap's channels), `<stem>.rrd` (a Rerun recording) and
//! `<stem>.summary.json`. Every writer takes the same [`Study`]: what one run of the
//! pipeline produced; [`Derived`] holds the comparison series they share (Euler lap time
//! along s, Δv, cumulative ΔT).

pub mod mcap;
pub mod rrd;
pub mod summary;

use std::path::{Path, PathBuf};

use crate::pipeline::{EnvelopeChoice, Optimal};
use crate::table::LapTable;

/// One study of a measured lap, as the output writers see it.
#[derive(Debug, Clone, Copy)]
pub struct Study<'a> {
    /// The input MCAP file.
    pub input: &'a Path,
    /// The measured lap on the distance grid.
    pub table: &'a LapTable,
    /// The g-g envelope used by Problem 1.
    pub envelope: &'a EnvelopeChoice,
    /// Problems 1 and 3, unless solving was skipped (`--no-solve`).
    pub optimal: Option<&'a Optimal>,
}

/// Euler lap time along s: t_k = Σ_{j<k} Δs / v_j, k = 0..N (N+1 entries).
pub fn euler_time(ds: f64, v: &[f64]) -> Vec<f64> {
    let mut t = Vec::with_capacity(v.len() + 1);
    let mut acc = 0.0;
    t.push(0.0);
    for x in v {
        acc += ds / x;
        t.push(acc);
    }
    t
}

/// Comparison series of an optimal lap against the measured one.
#[derive(Debug, Clone)]
pub struct Delta {
    /// v_opt − v_measured per node [m/s].
    pub dv: Vec<f64>,
    /// t_opt(s_k) − t_measured(s_k), k = 0..N-1 [s].
    pub dt: Vec<f64>,
    /// The optimal lap's Euler time at each node [s].
    pub t_opt: Vec<f64>,
}

impl Delta {
    /// Δv and cumulative ΔT of `v_opt` against the measured table.
    pub fn new(table: &LapTable, v_opt: &[f64]) -> Delta {
        let tm = euler_time(table.ds, &table.v_mps);
        let to = euler_time(table.ds, v_opt);
        let n = table.n().min(v_opt.len());
        Delta {
            dv: (0..n).map(|k| v_opt[k] - table.v_mps[k]).collect(),
            dt: (0..n).map(|k| to[k] - tm[k]).collect(),
            t_opt: to[..n].to_vec(),
        }
    }

    /// (mean, min, max) of Δv [m/s].
    pub fn dv_stats(&self) -> (f64, f64, f64) {
        let n = self.dv.len().max(1) as f64;
        let mean = self.dv.iter().sum::<f64>() / n;
        let min = self.dv.iter().copied().fold(f64::INFINITY, f64::min);
        let max = self.dv.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (mean, min, max)
    }
}

/// The comparison series of both problems, when solved.
pub struct Derived {
    /// Measured Euler time at each node [s].
    pub t_measured: Vec<f64>,
    pub p1: Option<Delta>,
    pub p3: Option<Delta>,
}

impl Derived {
    /// Computes the comparison series of a study.
    pub fn new(study: &Study<'_>) -> Derived {
        let t = euler_time(study.table.ds, &study.table.v_mps);
        Derived {
            t_measured: t[..study.table.n()].to_vec(),
            p1: study.optimal.map(|o| Delta::new(study.table, &o.p1.v_mps)),
            p3: study.optimal.map(|o| Delta::new(study.table, &o.p3.v_mps)),
        }
    }
}

/// `<dir>/<stem>.<ext>` for `input`: `dir` is `out_dir` or the input's directory. Refuses
/// a path that would be the input itself (outputs never overwrite the input).
pub fn output_path(input: &Path, out_dir: Option<&Path>, ext: &str) -> crate::Result<PathBuf> {
    let stem = input
        .file_stem()
        .ok_or_else(|| crate::Error::input(input, "output", "the input has no file name"))?;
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
        return Err(crate::Error::input(
            input,
            "output",
            format!("the output {} would overwrite the input", out.display()),
        ));
    }
    Ok(out)
}
