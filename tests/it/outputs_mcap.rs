//! Outputs of `ingest` (issue 5): the MCAP copy keeps every input record byte for byte
//! (checked here with the mcap crate and, independently, with the official Python reader),
//! lapmcap's channels decode with real clients (mcap-protobuf-support; jsonschema in JSON
//! mode), the summary has the keys of the CLI contract, and a run killed at any moment
//! leaves either the old outputs or complete new ones (MCAP, .rrd, summary), never a
//! partial file.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The fixture plus an attachment and two metadata records, so all record kinds are copied.
fn input_with_all_records(dir: &Path) -> PathBuf {
    let src = std::fs::read(common::repo().join("fixtures/oval.mcap")).unwrap();
    let out = dir.join("session.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&out).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("lapmcap-test")
        .create(f)
        .unwrap();
    for m in mcap::MessageStream::new(&src).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    w.attach(&mcap::Attachment {
        log_time: 5,
        create_time: 6,
        name: "setup.txt".into(),
        media_type: "text/plain".into(),
        data: std::borrow::Cow::Borrowed(b"front wing +2"),
    })
    .unwrap();
    for (name, k, v) in [("driver", "name", "A. Tester"), ("car", "chassis", "07")] {
        w.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata: BTreeMap::from([(k.to_string(), v.to_string())]),
        })
        .unwrap();
    }
    w.finish().unwrap();
    out
}

type Msg = (String, u32, u64, u64, Vec<u8>);

fn messages(data: &[u8]) -> Vec<Msg> {
    mcap::MessageStream::new(data)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.into_owned(),
            )
        })
        .collect()
}

fn ingest(input: &Path, out: &Path, extra: &[&str]) -> (PathBuf, PathBuf) {
    let o = Command::new(common::bin())
        .arg("ingest")
        .arg(input)
        .arg("--out-dir")
        .arg(out)
        .arg("--quiet")
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stem = input.file_stem().unwrap().to_string_lossy().to_string();
    (
        out.join(format!("{stem}.lapmcap.mcap")),
        out.join(format!("{stem}.summary.json")),
    )
}

#[test]
fn mcap_copy_is_faithful_and_channels_decode() {
    let dir = common::tmp("mcap_out");
    let input = input_with_all_records(&dir);
    let before = std::fs::read(&input).unwrap();
    for (enc, sub) in [("protobuf", "pb"), ("json", "json")] {
        let out = dir.join(sub);
        std::fs::create_dir_all(&out).unwrap();
        let (mcap_out, _) = ingest(&input, &out, &["--output-encoding", enc]);
        assert_eq!(std::fs::read(&input).unwrap(), before, "input untouched");
        let data = std::fs::read(&mcap_out).unwrap();
        // Every input message, unchanged, on the same topic with the same times and sequence.
        let inp = messages(&before);
        let copied: Vec<Msg> = messages(&data)
            .into_iter()
            .filter(|m| !m.0.starts_with("/lapmcap/"))
            .collect();
        assert_eq!(copied.len(), inp.len());
        assert!(
            copied == inp,
            "messages copied in order with identical bytes"
        );
        let summary = mcap::Summary::read(&data)
            .unwrap()
            .expect("summary section");
        assert!(!summary.chunk_indexes.is_empty(), "chunked and indexed");
        assert!(summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd"));
        assert_eq!(summary.attachment_indexes.len(), 1);
        let att = mcap::read::attachment(&data, &summary.attachment_indexes[0]).unwrap();
        assert_eq!(
            (
                att.name.as_str(),
                &att.data[..],
                att.log_time,
                att.create_time
            ),
            ("setup.txt", &b"front wing +2"[..], 5, 6)
        );
        let meta: Vec<_> = summary
            .metadata_indexes
            .iter()
            .map(|i| mcap::read::metadata(&data, i).unwrap())
            .collect();
        assert_eq!(meta.len(), 2);
        assert_eq!(meta[0].metadata["name"], "A. Tester");
        // Input channel ids are kept.
        let in_summary = mcap::Summary::read(&before).unwrap().unwrap();
        for (id, c) in &in_summary.channels {
            assert_eq!(summary.channels[id].topic, c.topic);
        }
        let Some(py) = common::python("mcap_copy_is_faithful_and_channels_decode") else {
            continue;
        };
        let o = Command::new(&py)
            .arg(common::repo().join("scripts/check_mcap_output.py"))
            .arg(&input)
            .arg(&mcap_out)
            .arg(common::repo().join("schemas"))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        println!("{enc}: {stdout}");
        assert_eq!(r["encoding"], enc);
        assert_eq!(r["copied_messages"], r["input_messages"]);
        assert_eq!(r["attachments"], 1);
        assert_eq!(r["metadata"], 2);
        let n = r["lapmcap_counts"]["/lapmcap/measured"].as_u64().unwrap();
        assert!(n > 250);
        for t in ["/lapmcap/p1", "/lapmcap/p3", "/lapmcap/delta"] {
            assert_eq!(r["lapmcap_counts"][t].as_u64(), Some(n), "{t}");
        }
        if enc == "protobuf" {
            rerun_importer_decodes(&py, &mcap_out, &dir);
        }
        // The decoded P1 speeds give back the lap time of the summary (Euler sum, λ·v = 1).
        let p1 = r["summary"]["p1_lap_time_s"].as_f64().unwrap();
        let euler = r["p1_euler_time_s"].as_f64().unwrap();
        assert!((p1 - euler).abs() < 1e-5 * p1, "{p1} vs {euler}");
    }
}

/// Rerun's own MCAP importer (`rerun mcap convert`, rerun-sdk of the crate's version)
/// decodes lapmcap's protobuf channels into structured columns.
fn rerun_importer_decodes(py: &Path, mcap_out: &Path, dir: &Path) {
    let rerun = py.with_file_name("rerun");
    let rrd = dir.join("imported.rrd");
    let o = Command::new(&rerun)
        .env("CI", "1")
        .args(["mcap", "convert"])
        .arg(mcap_out)
        .arg("-o")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "rerun mcap convert: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let print = |verbose: &[&str]| {
        let o = Command::new(&rerun)
            .env("CI", "1")
            .args(["rrd", "print"])
            .args(verbose)
            .arg(&rrd)
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let text = print(&[]);
    for (topic, schema) in [
        ("/lapmcap/measured", "lapmcap.LapNode"),
        ("/lapmcap/p1", "lapmcap.LapNode"),
        ("/lapmcap/delta", "lapmcap.DeltaNode"),
        ("/lapmcap/summary", "lapmcap.Summary"),
    ] {
        assert!(
            text.contains(&format!("- {topic} - data columns: [{schema}:message]")),
            "{topic} decoded by Rerun: {text}"
        );
    }
    assert!(
        print(&["-vv"]).contains(r#"Struct("s_m": Float64, "t_s": Float64, "v_mps": Float64"#),
        "LapNode fields as columns"
    );
}

#[test]
fn summary_has_the_contract_keys_and_sane_lap_times() {
    let dir = common::tmp("summary");
    let (_, summary) = ingest(&common::repo().join("fixtures/gp.mcap"), &dir, &[]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    let measured = s["lap_time_s"]["measured"].as_f64().unwrap();
    let p1 = s["lap_time_s"]["p1"].as_f64().unwrap();
    let p3 = s["lap_time_s"]["p3"].as_f64().unwrap();
    let clock = s["measured_clock_time_s"].as_f64().unwrap();
    let truth: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::repo().join("fixtures/gp.truth.json")).unwrap(),
    )
    .unwrap();
    let true_lap1 = truth["laps"][1]["lap_time_s"].as_f64().unwrap();
    println!(
        "gp lap {}: measured {measured:.3} s (Euler), clock {clock:.3} s, truth {true_lap1:.3} s; p1 {p1:.3} s ({:+.3} %), p3 {p3:.3} s ({:+.3} %)",
        s["lap"],
        100.0 * (p1 / measured - 1.0),
        100.0 * (p3 / measured - 1.0)
    );
    assert!((clock - true_lap1).abs() < 0.05);
    assert!(
        (p1 / measured - 1.0).abs() < 0.005,
        "Problem 1 within 0.5 %"
    );
    assert!(
        (p3 / measured - 1.0).abs() < 0.005,
        "Problem 3 within 0.5 %"
    );
    for k in ["c1", "c2", "c3", "r_pos", "r_neg"] {
        assert!(s["envelope"][k].is_f64(), "envelope.{k}");
    }
    for p in ["p1", "p3"] {
        let sv = &s["solver"][p];
        assert!(
            sv["status"].is_string() && sv["iterations"].is_u64() && sv["solve_time_s"].is_f64()
        );
        // DESIGN's tightness rule: every gap ≤ 1e-6, or a lap total of loss-cone slack
        // energy ≤ 1 kJ ((5) and (13) are checked by the solver itself).
        let gap = sv["max_relaxation_gap"].as_f64().unwrap();
        let slack = sv["relaxation_slack_j"].as_f64().unwrap();
        assert!(
            gap < 1e-6 || slack <= 1000.0,
            "{p}: gap {gap:e}, slack {slack} J"
        );
        assert_eq!(
            s["v_mps"][p].as_array().unwrap().len(),
            s["s_m"].as_array().unwrap().len()
        );
        // ΔT at the end equals the lap-time difference.
        let dt = s[p]["delta"]["dt_final_s"].as_f64().unwrap();
        assert!((dt - (s["lap_time_s"][p].as_f64().unwrap() - measured)).abs() < 1e-9);
    }
    // The measured profile's Euler sum is the measured lap time.
    let ds = s["ds_m"].as_f64().unwrap();
    let sum: f64 = s["v_mps"]["measured"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| ds / v.as_f64().unwrap())
        .sum();
    assert!((sum - measured).abs() < 1e-9);
}

/// "old", "new" (complete, checked) for one output file, or `None` when absent.
fn output_state(dir: &Path, name: &str) -> Option<&'static str> {
    let bytes = std::fs::read(dir.join(name)).ok()?;
    Some(if bytes == b"OLD" {
        "old"
    } else if name.ends_with(".mcap") {
        let s = mcap::Summary::read(&bytes)
            .expect("a replaced MCAP output is complete")
            .expect("summary");
        assert!(s.channels.values().any(|c| c.topic == "/lapmcap/summary"));
        assert_eq!(
            messages(&bytes).len() as u64,
            s.stats.unwrap().message_count
        );
        "new"
    } else if name.ends_with(".rrd") {
        // A complete recording starts with the RRD magic and ends with its footer.
        assert!(
            bytes.starts_with(b"RRF2"),
            "a replaced .rrd starts with its magic"
        );
        let tail = &bytes[bytes.len().saturating_sub(64)..];
        assert!(
            tail.windows(8).any(|w| w == b"RRF2FOOT"),
            "a replaced .rrd ends with its footer"
        );
        "new"
    } else {
        let v: serde_json::Value =
            serde_json::from_slice(&bytes).expect("a replaced summary is complete JSON");
        assert!(v["lap_time_s"]["p1"].is_f64());
        "new"
    })
}

/// A run killed (SIGKILL) at any moment — while solving, while staging, between any two
/// steps of the set's replacement (widened by `LAPMCAP_COMMIT_PAUSE_MS`) — leaves the
/// input untouched and never files of two runs side by side: every file present is
/// complete, all present files come from one run, and when the summary (the set's
/// marker) is there, the whole set is. Hidden temporaries a kill leaves are removed by
/// the next run.
#[test]
fn killed_run_leaves_old_or_complete_outputs() {
    let dir = common::tmp("killed");
    let input = common::repo().join("fixtures/oval.mcap");
    let before = std::fs::read(&input).unwrap();
    let outs = ["oval.lapmcap.mcap", "oval.rrd", "oval.summary.json"];
    let pause_ms = 120u64;
    let spawn = || {
        Command::new(common::bin())
            .arg("ingest")
            .arg(&input)
            .arg("--out-dir")
            .arg(&dir)
            .arg("--quiet")
            .env("LAPMCAP_COMMIT_PAUSE_MS", pause_ms.to_string())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let commit = std::time::Duration::from_millis(7 * pause_ms);
    let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
    let steps = 28;
    // The kills are placed by a full run's duration, which a busy machine stretches: a
    // round whose kills all land in one moment is followed by another, timed again (at
    // most three rounds; every kill of every round is checked).
    let mut full = std::time::Duration::ZERO;
    for i in 0..3 * steps {
        if i >= steps && outcomes.len() >= 3 {
            break;
        }
        if i % steps == 0 {
            // One full run for its duration; the replacement is its last 7 pauses.
            let t0 = std::time::Instant::now();
            assert!(spawn().wait().unwrap().success());
            full = t0.elapsed();
        }
        let i = i % steps;
        for name in outs {
            std::fs::write(dir.join(name), b"OLD").unwrap();
        }
        // Half the kills spread over the whole run, half over the replacement.
        let delay = if i % 2 == 0 {
            full.mul_f64(0.2 + 0.9 * i as f64 / steps as f64)
        } else {
            full.saturating_sub(commit) + commit.mul_f64(i as f64 / steps as f64)
        };
        let mut child = spawn();
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL: no chance to clean up
        let _ = child.wait();
        let states: Vec<Option<&str>> = outs.iter().map(|n| output_state(&dir, n)).collect();
        let present: Vec<&str> = states.iter().flatten().copied().collect();
        assert!(
            present.iter().all(|s| *s == "old") || present.iter().all(|s| *s == "new"),
            "kill at {delay:?}: files of two runs side by side: {states:?}"
        );
        if states[2].is_some() {
            assert!(
                states.iter().all(Option::is_some),
                "kill at {delay:?}: a summary without its whole set: {states:?}"
            );
        }
        let label = format!("{states:?}");
        *outcomes.entry(label).or_insert(0) += 1;
        let stray: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| !outs.contains(&n.as_str()))
            .collect();
        assert!(
            stray
                .iter()
                .all(|n| n.starts_with('.') && n.contains(".lapmcap-tmp-")),
            "only hidden temporaries may remain after a kill: {stray:?}"
        );
    }
    println!("kills of a {full:?} run: {outcomes:#?}");
    assert!(
        outcomes.len() >= 3,
        "the kills hit several moments: {outcomes:?}"
    );
    // The next complete run sweeps whatever a kill left behind.
    assert!(Command::new(common::bin())
        .arg("ingest")
        .arg(&input)
        .arg("--out-dir")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap()
        .status
        .success());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names, {
        let mut v: Vec<String> = outs.iter().map(|s| s.to_string()).collect();
        v.sort();
        v
    });
    assert_eq!(std::fs::read(&input).unwrap(), before, "input untouched");
}
