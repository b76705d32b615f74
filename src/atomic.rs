//! Writing outputs safely. Every file lapmcap writes is built in an unnamed temporary
//! file in the destination's directory (Linux `O_TMPFILE`, through `rustix`'s safe
//! system-call wrappers), given a hidden name only once it is complete and synced, and
//! renamed over the destination at once. A run that is killed while writing leaves
//! nothing behind; an existing output is replaced only by a finished one. Where unnamed
//! files are not supported, a hidden named temporary file is used and removed on error.
//! [`Staged`] files can be committed one by one, or as a set ([`replace_set`]) that
//! replaces a previous set without ever leaving files of two runs side by side.
//! [`check_writable`] tries the destination before any work is done.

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

/// Replaces a set of outputs as one: a reader never sees files of two runs side by side.
/// The last file of `files` is the set's marker (the summary): removed first, renamed
/// last. Steps:
/// 1. every staged file gets its hidden temporary name (the step that fails on a full or
///    read-only disk: nothing has changed then, and the temporaries are removed);
/// 2. the previous set's files are removed, the marker first;
/// 3. the new files are renamed into place, the marker last; the directory is synced.
///
/// A SIGKILL during step 2 leaves part of the old set without its marker, during step 3
/// part of the new set without its marker: never an old file beside a new one, and a
/// marker present means its whole set is. (A SIGKILL within step 1 can leave hidden
/// temporaries, which the next run's [`check_writable`] removes.)
pub fn replace_set(mut files: Vec<Staged>) -> Result<()> {
    let mut names = Vec::with_capacity(files.len());
    for f in &mut files {
        names.push(f.link()?);
    }
    test_pause();
    for f in files.iter().rev() {
        match std::fs::remove_file(&f.path) {
            Ok(()) => test_pause(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&f.path, e)),
        }
    }
    for (f, tmp) in files.iter_mut().zip(&names) {
        std::fs::rename(tmp, &f.path).map_err(|e| Error::io(&f.path, e))?;
        f.named = None;
        test_pause();
    }
    let mut dirs: Vec<PathBuf> = files.iter().map(|f| dir_of(&f.path)).collect();
    dirs.dedup();
    for d in dirs {
        // Durability of the renames; a directory that cannot be opened for it is fine.
        if let Ok(dir) = File::open(&d) {
            let _ = dir.sync_all();
        }
    }
    Ok(())
}

/// For crash-consistency tests only: `LAPMCAP_COMMIT_PAUSE_MS` makes [`replace_set`]
/// sleep after each step, so a test can kill it between any two.
fn test_pause() {
    if let Some(ms) = std::env::var("LAPMCAP_COMMIT_PAUSE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

/// Checks, before any work, that the outputs `paths` can be written: their directory
/// exists and takes a file (a read-only or full file system fails here with the OS's
/// own words, naming the directory). Also removes hidden temporaries of these outputs
/// that a killed run left behind.
pub fn check_writable(paths: &[PathBuf]) -> Result<()> {
    let mut dirs: Vec<PathBuf> = paths.iter().map(|p| dir_of(p)).collect();
    dirs.sort();
    dirs.dedup();
    for p in paths {
        sweep_stale(p);
    }
    for d in dirs {
        let probe = d.join(".lapmcap-write-probe");
        let (staged, ()) = stage(&probe, |f| {
            f.write_all(&[0u8; 4096]).map_err(|e| Error::io(&d, e))
        })
        .map_err(|e| match e {
            Error::Io { source, .. } => Error::io(&d, source),
            e => e,
        })?;
        drop(staged);
    }
    Ok(())
}

/// Removes `.<name>.lapmcap-tmp-<pid>` beside `path` when that process is gone.
fn sweep_stale(path: &Path) {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let prefix = format!(".{name}.lapmcap-tmp-");
    let Ok(entries) = std::fs::read_dir(dir_of(path)) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = n.strip_prefix(&prefix).and_then(|p| p.parse::<u32>().ok()) {
            let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
            if !alive {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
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
