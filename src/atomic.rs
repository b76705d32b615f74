//! Writing outputs safely. Every file lapmcap writes is built in an unnamed temporary
//! file in the destination's directory (Linux `O_TMPFILE`, through `rustix`'s safe
//! system-call wrappers), given a hidden name only once it is complete and synced, and
//! renamed over the destination at once. A run that is killed while writing leaves
//! nothing behind; an existing output is replaced only by a finished one. Where unnamed
//! files are not supported, a hidden named temporary file is used and removed on error.
//! [`Staged`] files can be committed one by one or as a set ([`commit_all`]).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A complete output that is not yet visible under its name.
#[derive(Debug)]
pub struct Staged {
    path: PathBuf,
    file: File,
    /// The hidden name of a named temporary (when unnamed files are unsupported), removed
    /// on drop unless committed.
    named: Option<PathBuf>,
}

/// The hidden temporary name used while `path` is linked into place.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.lapmcap-tmp-{}", std::process::id()))
}

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(target_os = "linux")]
fn unnamed_in(dir: &Path) -> Option<File> {
    use rustix::fs::{Mode, OFlags, CWD};
    rustix::fs::openat(
        CWD,
        dir,
        OFlags::TMPFILE | OFlags::RDWR | OFlags::CLOEXEC,
        Mode::from_raw_mode(0o644),
    )
    .ok()
    .map(File::from)
}

#[cfg(not(target_os = "linux"))]
fn unnamed_in(_dir: &Path) -> Option<File> {
    None
}

/// Gives an unnamed file the name `tmp`.
#[cfg(target_os = "linux")]
fn link_unnamed(f: &File, tmp: &Path) -> std::io::Result<()> {
    use rustix::fs::{AtFlags, CWD};
    use std::os::fd::AsRawFd;
    let src = format!("/proc/self/fd/{}", f.as_raw_fd());
    rustix::fs::linkat(CWD, src.as_str(), CWD, tmp, AtFlags::SYMLINK_FOLLOW)
        .map_err(std::io::Error::from)
}

#[cfg(not(target_os = "linux"))]
fn link_unnamed(_f: &File, _tmp: &Path) -> std::io::Result<()> {
    Err(std::io::Error::other(
        "unnamed temporary files are Linux-only",
    ))
}

/// Builds `path`'s new content through `write` without making it visible. On an error
/// nothing is left behind and `path` is as it was.
pub fn stage<T>(path: &Path, write: impl FnOnce(&mut File) -> Result<T>) -> Result<(Staged, T)> {
    let (mut file, named) = match unnamed_in(&dir_of(path)) {
        Some(f) => (f, None),
        None => {
            let tmp = temp_path(path);
            let f = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .open(&tmp)
                .map_err(|e| Error::io(path, e))?;
            (f, Some(tmp))
        }
    };
    let staged = |file| Staged {
        path: path.to_path_buf(),
        file,
        named: named.clone(),
    };
    let value = match write(&mut file) {
        Ok(v) => v,
        Err(e) => {
            drop(staged(file));
            return Err(e);
        }
    };
    let s = staged(file);
    s.file.sync_all().map_err(|e| Error::io(path, e))?;
    Ok((s, value))
}

impl Staged {
    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Gives the content its hidden temporary name (step one of a commit).
    fn link(&mut self) -> Result<PathBuf> {
        match &self.named {
            Some(tmp) => Ok(tmp.clone()),
            None => {
                let tmp = temp_path(&self.path);
                link_unnamed(&self.file, &tmp).map_err(|e| Error::io(&self.path, e))?;
                self.named = Some(tmp.clone());
                Ok(tmp)
            }
        }
    }

    /// Makes the content visible under its name, replacing what was there.
    pub fn commit(self) -> Result<()> {
        commit_all(vec![self])
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Not committed: an unnamed file vanishes with its descriptor, a named one is removed.
        if let Some(tmp) = &self.named {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Commits a set of staged outputs: every one is first given its hidden name (the step
/// that can fail on a full or read-only disk, before anything is replaced), then each is
/// renamed over its destination. On an error before the renames no destination has
/// changed and no temporary remains.
pub fn commit_all(mut files: Vec<Staged>) -> Result<()> {
    let mut names = Vec::with_capacity(files.len());
    for f in &mut files {
        names.push(f.link()?);
    }
    for (f, tmp) in files.iter_mut().zip(&names) {
        std::fs::rename(tmp, &f.path).map_err(|e| Error::io(&f.path, e))?;
        // Renamed: nothing left to remove on drop.
        f.named = None;
    }
    Ok(())
}

/// Writes `path` through `write`, atomically (see the module docs). On any error `path` is
/// left as it was and no temporary file remains.
pub fn write_atomic<T>(path: &Path, write: impl FnOnce(&mut File) -> Result<T>) -> Result<T> {
    let (staged, value) = stage(path, write)?;
    staged.commit()?;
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
        // A staged set: nothing visible until committed, then all of it.
        let q = dir.join("y.txt");
        let (a, ()) = stage(&p, |f| f.write_all(b"third").map_err(|e| Error::io(&p, e))).unwrap();
        let (b, ()) = stage(&q, |f| f.write_all(b"one").map_err(|e| Error::io(&q, e))).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert!(!q.exists());
        commit_all(vec![a, b]).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"third");
        assert_eq!(std::fs::read(&q).unwrap(), b"one");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
