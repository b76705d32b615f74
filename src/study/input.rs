//! The input of a study: the bytes of one file, mapped read-only (an MCAP file). The
//! analysis and the faithful copy into `<stem>.lapmcap.mcap` read the very same bytes.
//! The input is never modified.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::ingest::reader;

/// One input file and its bytes.
pub struct Input {
    pub path: PathBuf,
    data: memmap2::Mmap,
}

impl Input {
    /// Maps `path` read-only.
    pub fn open(path: &Path) -> Result<Input> {
        Ok(Input {
            path: path.to_path_buf(),
            data: reader::map_file(path)?,
        })
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.data
    }

    /// The file name without its extension (the stem of every output).
    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}
