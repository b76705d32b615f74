//! The comparison outputs of `ingest` (DESIGN.md, "Data contracts"): the Rerun recording
//! (`rrd`), and beside it the MCAP copy with `/lapmcap/...` channels and the summary JSON.
//! Every writer takes the same [`Study`]: what one run of the pipeline produced.

use std::path::{Path, PathBuf};

use crate::pipeline::{EnvelopeChoice, Optimal};
use crate::table::LapTable;

pub mod rrd;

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
