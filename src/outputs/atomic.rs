//! Writing outputs safely, through the `atomic-write-file` crate: every file lapmcap
//! writes is built in an unnamed temporary file in the destination's directory (Linux
//! `O_TMPFILE`), given a name only once complete and synced, and renamed over the
//! destination. A run that is killed mid-write leaves nothing behind, and an existing
//! output is replaced only by a finished one.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use atomic_write_file::AtomicWriteFile;

use crate::error::{Error, Result};

/// Writes `path` through `write`, atomically (see the module docs). On any error `path` is
/// left as it was and no temporary file remains.
pub fn write_atomic<T>(path: &Path, write: impl FnOnce(&mut File) -> Result<T>) -> Result<T> {
    let mut file = AtomicWriteFile::options()
        .read(true)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    // On an error the file is dropped, which discards the temporary.
    let value = write(file.as_file_mut())?;
    file.commit().map_err(|e| Error::io(path, e))?;
    Ok(value)
}

/// Writes bytes atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |f| f.write_all(bytes).map_err(|e| Error::io(path, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_only_when_complete() {
        let dir = std::env::temp_dir().join(format!("lapmcap-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.txt");
        write_bytes_atomic(&p, b"first").unwrap();
        let r: Result<()> = write_atomic(&p, |f| {
            f.write_all(b"partial").unwrap();
            Err(Error::Usage("interrupted".into()))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"first");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
        write_bytes_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
