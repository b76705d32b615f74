//! Helpers shared by the integration tests: locating `../shared`, the Python reference
//! environment and headless Chromium, with the skip/fail rules of the project
//! (LAPMCAP_REQUIRE_SHARED=1, LAPMCAP_REQUIRE_PYTHON=1 and LAPMCAP_REQUIRE_BROWSER=1
//! turn a skip into a failure).
//! A test that skips says so on stderr and appends its name to the file named by
//! `LAPMCAP_SKIP_LOG` (set by `scripts/test`), so the closing count reports it as
//! skipped, not passed.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn required(var: &str) -> bool {
    std::env::var(var).map(|v| v == "1").unwrap_or(false)
}

/// `../shared` beside the repository (or `$LAPMCAP_SHARED`), or `None` after printing
/// that the test skipped. Panics when LAPMCAP_REQUIRE_SHARED=1 and it is missing.
pub fn shared(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("LAPMCAP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("..").join("shared"));
    if dir.join("DESIGN.md").is_file() {
        return Some(dir);
    }
    if required("LAPMCAP_REQUIRE_SHARED") {
        panic!(
            "{test}: ../shared not found at {} and LAPMCAP_REQUIRE_SHARED=1",
            dir.display()
        );
    }
    skipped(test, &format!("../shared not found at {}", dir.display()));
    None
}

/// Records that `test` skipped, and why.
pub fn skipped(test: &str, why: &str) {
    eprintln!("{test}: SKIPPED ({why})");
    if let Some(log) = std::env::var_os("LAPMCAP_SKIP_LOG") {
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
        {
            let _ = writeln!(f, "{test}: {why}");
        }
    }
}

/// The Python of the reference environment (`$LAPMCAP_PYTHON` or `.venv/bin/python`,
/// made by `scripts/setup-python`), or `None` after printing that the test skipped.
/// Panics when LAPMCAP_REQUIRE_PYTHON=1 and it is missing.
pub fn python(test: &str) -> Option<PathBuf> {
    let py = std::env::var_os("LAPMCAP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".venv").join("bin").join("python"));
    if py.is_file() {
        return Some(py);
    }
    if required("LAPMCAP_REQUIRE_PYTHON") {
        panic!("{test}: reference Python not found at {} and LAPMCAP_REQUIRE_PYTHON=1 (run scripts/setup-python)", py.display());
    }
    skipped(
        test,
        &format!(
            "reference Python not found at {}; run scripts/setup-python",
            py.display()
        ),
    );
    None
}

/// Headless Chromium (`$LAPMCAP_CHROMIUM`, else `chromium` or `chromium-browser` on the
/// PATH), or `None` after printing that the test skipped. Panics when
/// LAPMCAP_REQUIRE_BROWSER=1 (set by `.ci/run`, which installs it) and it is missing.
pub fn browser(test: &str) -> Option<PathBuf> {
    let found = std::env::var_os("LAPMCAP_CHROMIUM")
        .map(PathBuf::from)
        .filter(|p| p.is_file())
        .or_else(|| {
            let path = std::env::var_os("PATH")?;
            std::env::split_paths(&path).find_map(|d| {
                ["chromium", "chromium-browser"]
                    .iter()
                    .map(|n| d.join(n))
                    .find(|p| p.is_file())
            })
        });
    if found.is_some() {
        return found;
    }
    if required("LAPMCAP_REQUIRE_BROWSER") {
        panic!(
            "{test}: chromium not found and LAPMCAP_REQUIRE_BROWSER=1 (apt-get install chromium)"
        );
    }
    skipped(
        test,
        "chromium not found (apt-get install chromium, or set LAPMCAP_CHROMIUM)",
    );
    None
}

/// A fresh temporary directory under the target dir, unique per test name.
pub fn tmp(test: &str) -> PathBuf {
    let base = std::env::var_os("CARGO_TARGET_TMPDIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let d = base.join(format!("lapmcap-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// Path of the built `lapmcap` binary.
pub fn bin() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_lapmcap"))
}
