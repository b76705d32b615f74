//! The output set under failing file systems (issue 14): a full disk (a small tmpfs,
//! mounted in a user and mount namespace made with `unshare -rm`, so it works without
//! privileges where user namespaces are allowed, and is skipped where they are not), a
//! read-only directory (a read-only bind mount in such a namespace) and a file size limit
//! (`ulimit -f` with SIGXFSZ ignored: writes fail with EFBIG, no namespace needed). Each
//! run must exit 2 with the OS's own words naming the file or directory, leave the
//! previous set exactly as it was and no temporary behind. The SIGKILL cases are in
//! `outputs_mcap::killed_run_leaves_old_or_complete_outputs`.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

const OUTS: [&str; 3] = ["oval.lapmcap.mcap", "oval.rrd", "oval.summary.json"];

/// Runs `script` with `sh` inside a new user and mount namespace, or `None` (after
/// recording a skip) when the system does not allow one.
fn in_namespace(test: &str, script: &str, env: &[(&str, &Path)]) -> Option<String> {
    let probe = Command::new("unshare").args(["-rm", "true"]).output();
    if !probe.map(|o| o.status.success()).unwrap_or(false) {
        common::skipped(test, "unshare -rm (user namespaces) not available");
        return None;
    }
    let mut c = Command::new("unshare");
    c.args(["-rm", "sh", "-c", script]);
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    Some(format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    ))
}

/// [`OLD`] writes the previous set; [`RUN`] runs `ingest` and reports: `rc=N`, the stderr line, then one line per file left: name and first bytes.
const OLD: &str = r#"
for f in oval.lapmcap.mcap oval.rrd oval.summary.json; do printf OLD > "$D/$f"; done
"#;
const RUN: &str = r#"
"$BIN" ingest "$IN" --out-dir "$D" --quiet > /dev/null 2> "$D.err"
echo "rc=$?"
echo "err=$(cat "$D.err")"
for f in $(ls -A "$D"); do echo "file=$f $(head -c 3 "$D/$f" | od -An -c | tr -d ' ')"; done
"#;

/// (exit code, stderr, files left with their first bytes) from a [`RUN`] report.
fn parse(report: &str) -> (i32, String, Vec<(String, String)>) {
    let rc = report
        .lines()
        .find_map(|l| l.strip_prefix("rc="))
        .unwrap_or_else(|| panic!("no rc in: {report}"))
        .trim()
        .parse()
        .unwrap();
    let err = report
        .lines()
        .find_map(|l| l.strip_prefix("err="))
        .unwrap_or_default()
        .to_string();
    let files = report
        .lines()
        .filter_map(|l| l.strip_prefix("file="))
        .map(|l| {
            let (n, head) = l.split_once(' ').unwrap_or((l, ""));
            (n.to_string(), head.trim().to_string())
        })
        .collect();
    (rc, err, files)
}

fn assert_previous_set_intact(files: &[(String, String)], extra: &[&str], what: &str) {
    for name in OUTS {
        let f = files.iter().find(|(n, _)| n == name);
        assert_eq!(
            f.map(|f| f.1.as_str()),
            Some("OLD"),
            "{what}: the previous {name} is intact: {files:?}"
        );
    }
    let stray: Vec<&String> = files
        .iter()
        .map(|(n, _)| n)
        .filter(|n| !OUTS.contains(&n.as_str()) && !extra.contains(&n.as_str()))
        .collect();
    assert!(stray.is_empty(), "{what}: nothing else left: {stray:?}");
}

fn dirs(test: &str) -> (PathBuf, PathBuf) {
    let base = common::tmp(test);
    let d = base.join("out");
    std::fs::create_dir_all(&d).unwrap();
    (base, d)
}

#[test]
fn full_disk_leaves_the_previous_set() {
    let (base, d) = dirs("full-disk");
    let input = common::repo().join("fixtures/oval.mcap");
    // Free space left on a 2 MiB tmpfs before the run [KiB]: none (the directory check
    // fails before any work), and amounts that fail while staging the MCAP, the
    // recording or the summary (they need about 480, 830 and 32 KiB).
    let mut seen = Vec::new();
    for free_kb in [0u64, 200, 600, 1100, 1330] {
        let script = format!(
            "set -e; mount -t tmpfs -o size=2048k tmpfs \"$D\"; {OLD} \
             dd if=/dev/zero of=\"$D/.fill\" bs=1k count={} 2>/dev/null || true; set +e; {RUN}",
            if free_kb == 0 {
                4096
            } else {
                2048 - 16 - free_kb
            }
        );
        let Some(report) = in_namespace(
            "full_disk_leaves_the_previous_set",
            &script,
            &[("D", &d), ("BIN", common::bin()), ("IN", &input)],
        ) else {
            return;
        };
        let (rc, err, files) = parse(&report);
        println!("{free_kb} KiB free: exit {rc}: {err}");
        assert_eq!(rc, 2, "{free_kb} KiB free: {report}");
        assert!(
            err.contains("No space left on device"),
            "{free_kb} KiB free: the OS's words: {err}"
        );
        assert!(!err.contains("not a readable MCAP"), "{err}");
        assert!(
            err.contains(&*d.to_string_lossy()),
            "names the place: {err}"
        );
        if free_kb == 0 {
            // The directory check, before any work.
            assert!(
                err.contains(&format!("{}: No space left on device", d.display())),
                "{err}"
            );
        }
        assert_previous_set_intact(&files, &[".fill"], &format!("{free_kb} KiB free"));
        seen.push(err);
    }
    // The runs failed at different outputs.
    seen.sort();
    seen.dedup();
    assert!(seen.len() >= 3, "failures at several outputs: {seen:#?}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn read_only_directory_fails_before_the_work() {
    let (base, d) = dirs("read-only");
    let input = common::repo().join("fixtures/oval.mcap");
    let script = format!(
        "set -e; for f in {}; do printf OLD > \"$D/$f\"; done; \
         mount --bind \"$D\" \"$D\"; mount -o remount,bind,ro \"$D\"; set +e; \
         start=$(date +%s%N); \"$BIN\" ingest \"$IN\" --out-dir \"$D\" --quiet > /dev/null 2> \"$D.err\"; \
         echo \"rc=$?\"; echo \"ms=$(( ($(date +%s%N) - start) / 1000000 ))\"; \
         echo \"err=$(cat \"$D.err\")\"; \
         for f in $(ls -A \"$D\"); do echo \"file=$f $(head -c 3 \"$D/$f\" | od -An -c | tr -d ' ')\"; done",
        OUTS.join(" ")
    );
    let Some(report) = in_namespace(
        "read_only_directory_fails_before_the_work",
        &script,
        &[("D", &d), ("BIN", common::bin()), ("IN", &input)],
    ) else {
        return;
    };
    let (rc, err, files) = parse(&report);
    let ms: u64 = report
        .lines()
        .find_map(|l| l.strip_prefix("ms="))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    println!("read-only: exit {rc} after {ms} ms: {err}");
    assert_eq!(rc, 2, "{report}");
    assert!(err.contains("Read-only file system"), "{err}");
    assert!(err.contains(&*d.to_string_lossy()), "{err}");
    assert_previous_set_intact(&files, &[], "read-only");
    // Refused before reading and solving (a full run takes about 0.6 s).
    let t0 = std::time::Instant::now();
    let o = Command::new(common::bin())
        .arg("ingest")
        .arg(&input)
        .arg("--out-dir")
        .arg(base.join("ok"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success());
    let full_ms = t0.elapsed().as_millis() as u64;
    assert!(
        ms * 3 < full_ms,
        "refused in {ms} ms, a full run takes {full_ms} ms"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn file_size_limit_leaves_the_previous_set() {
    let (base, d) = dirs("fsize");
    let input = common::repo().join("fixtures/oval.mcap");
    for name in OUTS {
        std::fs::write(d.join(name), b"OLD").unwrap();
    }
    // bash's ulimit -f counts KiB; SIGXFSZ ignored, so the write fails with EFBIG.
    for limit_kb in [100u64, 600] {
        let o = Command::new("bash")
            .args([
                "-c",
                &format!(
                    "trap '' XFSZ; ulimit -f {limit_kb}; exec \"$BIN\" ingest \"$IN\" --out-dir \"$D\" --quiet"
                ),
            ])
            .env("BIN", common::bin())
            .env("IN", &input)
            .env("D", &d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!(
            "ulimit -f {limit_kb}: exit {:?}: {}",
            o.status.code(),
            err.trim()
        );
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("File too large"), "{err}");
        let files: Vec<(String, String)> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                let head: Vec<u8> = std::fs::read(e.path())
                    .unwrap()
                    .into_iter()
                    .take(3)
                    .collect();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    String::from_utf8_lossy(&head).into_owned(),
                )
            })
            .collect();
        assert_previous_set_intact(&files, &[], &format!("ulimit -f {limit_kb}"));
    }
    let _ = std::fs::remove_dir_all(&base);
}
