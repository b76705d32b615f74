//! `lapmcap batch` over the season fixture (issue 23): 12 simulated sessions on two
//! tracks in the canonical, split, ROS 2 and protobuf layouts (with their maps, from the
//! manifest's TAB column), with and without noise and with the driver options, plus a
//! truncated file and an MCAP without telemetry. The lap rows equal, value for value,
//! what `ingest --json` reports for each lap (and the segment rows the summary's
//! segments); the two bad files are error rows, the 12 land, the exit code is 1; a
//! second run writes nothing (mtimes); shards 0..3 of 4 run one by one (by flag, by the
//! Slurm array variables and by a Kubernetes Indexed Job's index) give the same dataset.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Instant, SystemTime};

use polars::prelude::*;
use rayon::prelude::*;

use lapmcap::sim::driver::DriverOptions;
use lapmcap::sim::write::Layout;
use lapmcap::sim::{self, BrakeEarly, SimOptions, SimTrack};
use lapmcap::vehicle::Vehicle;

use crate::common;

/// One simulated session of the season: (dir, name, track, layout, map, options).
struct Spec {
    dir: &'static str,
    name: &'static str,
    track: &'static str,
    layout: Layout,
    map: Option<&'static str>,
    opts: SimOptions,
}

fn spec(
    dir: &'static str,
    name: &'static str,
    layout: Layout,
    map: Option<&'static str>,
    seed: u64,
    f: impl FnOnce(&mut SimOptions),
) -> Spec {
    let mut opts = SimOptions {
        laps: 1,
        seed,
        rate_hz: 50.0,
        ..SimOptions::default()
    };
    f(&mut opts);
    let track = if dir == "oval" {
        "oval.toml"
    } else {
        "lapmcap-gp.toml"
    };
    Spec {
        dir,
        name,
        track,
        layout,
        map,
        opts,
    }
}

/// Writes the season under `dir` and its manifest; returns the manifest's path.
fn season(dir: &Path) -> PathBuf {
    use Layout::*;
    let specs = vec![
        spec("oval", "fp1", Canonical, None, 1, |_| {}),
        spec("oval", "fp2", Canonical, None, 2, |o| {
            o.laps = 2;
            o.noise = false;
        }),
        spec("oval", "fp3", Split, Some("split.toml"), 3, |_| {}),
        spec("oval", "quali", Ros2, Some("ros2.toml"), 4, |_| {}),
        spec("oval", "race", Protobuf, Some("protobuf.toml"), 5, |_| {}),
        spec("oval", "coast", Canonical, None, 6, |o| {
            o.driver = DriverOptions {
                lift_and_coast_m: 60.0,
                ..DriverOptions::default()
            }
        }),
        spec("oval", "sat", Canonical, None, 7, |o| {
            o.driver = DriverOptions {
                throttle_saturation: 0.9,
                throttle_noise: 0.01,
                ..DriverOptions::default()
            }
        }),
        spec("gp", "fp1", Canonical, None, 8, |_| {}),
        spec("gp", "fp2", Split, Some("split.toml"), 9, |o| {
            o.noise = false
        }),
        spec("gp", "quali", Ros2, Some("ros2.toml"), 10, |_| {}),
        spec("gp", "race", Protobuf, Some("protobuf.toml"), 11, |_| {}),
        spec("gp", "brake", Canonical, None, 12, |o| {
            o.brake_early = vec![BrakeEarly {
                corner_s_m: 2250.0,
                metres: 15.0,
            }]
        }),
    ];
    let repo = common::repo();
    let vehicle = Vehicle::f1_hybrid();
    specs.par_iter().for_each(|s| {
        let track = SimTrack::load(&repo.join("fixtures/tracks").join(s.track)).unwrap();
        let session = sim::simulate(&track, &vehicle, &s.opts).unwrap();
        let d = dir.join(s.dir);
        std::fs::create_dir_all(&d).unwrap();
        sim::write::write_session(
            &d.join(format!("{}.mcap", s.name)),
            None,
            &session,
            s.layout,
        )
        .unwrap();
    });
    // A session cut off mid-record.
    let whole = std::fs::read(dir.join("oval/fp1.mcap")).unwrap();
    std::fs::create_dir_all(dir.join("bad")).unwrap();
    std::fs::write(
        dir.join("bad/truncated.mcap"),
        &whole[..whole.len() * 6 / 10],
    )
    .unwrap();
    let mut m = String::from("# the season: PATH [TAB MAP]\n\n");
    for s in &specs {
        m.push_str(&format!("{}/{}.mcap", s.dir, s.name));
        if let Some(map) = s.map {
            m.push_str(&format!(
                "\t{}",
                repo.join("fixtures/maps").join(map).display()
            ));
        }
        m.push('\n');
    }
    m.push_str("bad/truncated.mcap   # cut off\n");
    m.push_str(&format!(
        "{}\n",
        repo.join("fixtures/decode-types.mcap").display()
    ));
    let manifest = dir.join("season.txt");
    std::fs::write(&manifest, m).unwrap();
    manifest
}

fn batch(manifest: &Path, out: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(common::bin());
    c.arg("batch")
        .arg("--manifest")
        .arg(manifest)
        .arg("--out")
        .arg(out)
        .args(args)
        .arg("--json");
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(v);
    }
    c.envs(env.iter().copied());
    c.output().unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// Every file under `dir` (relative) with its modification time.
fn files(dir: &Path) -> BTreeMap<PathBuf, SystemTime> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let t = std::fs::metadata(&p).unwrap().modified().unwrap();
                out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), t);
            }
        }
    }
    out
}

fn parquet(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap())
        .finish()
        .unwrap()
}

fn f64s(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    let c = df.column(name).unwrap().f64().unwrap();
    (0..c.len()).map(|i| c.get(i)).collect()
}

fn strs(df: &DataFrame, name: &str) -> Vec<Option<String>> {
    let c = df.column(name).unwrap().str().unwrap();
    (0..c.len()).map(|i| c.get(i).map(str::to_string)).collect()
}

fn i64s(df: &DataFrame, name: &str) -> Vec<Option<i64>> {
    let c = df.column(name).unwrap().i64().unwrap();
    (0..c.len()).map(|i| c.get(i)).collect()
}

fn bools(df: &DataFrame, name: &str) -> Vec<Option<bool>> {
    let c = df.column(name).unwrap().bool().unwrap();
    (0..c.len()).map(|i| c.get(i)).collect()
}

/// `ingest --json --lap N` of one session (and the summary it writes).
fn ingest(
    input: &Path,
    map: Option<&Path>,
    lap: i64,
    out: &Path,
) -> (serde_json::Value, serde_json::Value) {
    let mut c = Command::new(common::bin());
    c.arg("ingest")
        .arg(input)
        .args(["--json", "--lap", &lap.to_string()]);
    if let Some(m) = map {
        c.arg("--map").arg(m);
    }
    let o = c.arg("--out-dir").arg(out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stem = input.file_stem().unwrap().to_string_lossy().into_owned();
    let summary = std::fs::read_to_string(out.join(format!("{stem}.summary.json"))).unwrap();
    (json(&o), serde_json::from_str(&summary).unwrap())
}

fn num(v: &serde_json::Value) -> Option<f64> {
    v.as_f64()
}

#[test]
fn batch_season_equals_ingest_is_idempotent_and_shards() {
    let dir = common::tmp("batch_season");
    let manifest = season(&dir.join("season"));
    let manifest_text = std::fs::read_to_string(&manifest).unwrap();
    let maps: BTreeMap<String, Option<PathBuf>> = manifest_text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let l = l.split('#').next().unwrap().trim();
            let mut p = l.split('\t');
            let f = p.next().unwrap().trim().to_string();
            (f, p.next().map(PathBuf::from))
        })
        .collect();

    // First run: 12 sessions land, the two bad files are error rows, exit 1.
    let out = dir.join("ds");
    let t0 = Instant::now();
    let first = batch(&manifest, &out, &[], &[]);
    let first_s = t0.elapsed().as_secs_f64();
    assert_eq!(
        first.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let r = json(&first);
    assert_eq!(r["schema_version"], "1.0.0");
    assert_eq!(
        (
            r["entries"].as_u64(),
            r["studied"].as_u64(),
            r["failed"].as_u64()
        ),
        (Some(14), Some(12), Some(2))
    );
    let laps_studied = r["laps_studied"].as_u64().unwrap();
    assert_eq!(laps_studied, 13, "one lap per session, two in oval/fp2");
    for s in r["sessions"].as_array().unwrap() {
        let input = s["input"].as_str().unwrap();
        if input.contains("truncated") {
            assert_eq!(s["status"], "failed");
            assert!(
                s["error"]
                    .as_str()
                    .unwrap()
                    .contains("truncated.mcap: not a readable MCAP file"),
                "{s}"
            );
        } else if input.contains("decode-types") {
            assert_eq!(s["status"], "failed");
            assert!(
                s["error"]
                    .as_str()
                    .unwrap()
                    .contains("no telemetry channel found"),
                "{s}"
            );
        } else {
            assert_eq!(s["status"], "studied", "{s}");
        }
    }
    let before = files(&out);
    // 14 laps files, 12 segments files, 14 records.
    let count = |p: &str| before.keys().filter(|k| k.starts_with(p)).count();
    assert_eq!(
        (count("laps"), count("segments"), count("_state")),
        (14, 12, 14)
    );

    // The error rows name the file and the reason.
    let bad = parquet(&out.join("laps/event=bad/session=truncated.parquet"));
    assert_eq!(bad.height(), 1);
    assert_eq!(i64s(&bad, "lap"), vec![None]);
    assert!(strs(&bad, "error")[0]
        .as_deref()
        .unwrap()
        .contains("truncated.mcap: not a readable MCAP file"));
    let none = parquet(&out.join("laps/event=fixtures/session=decode-types.parquet"));
    assert!(strs(&none, "error")[0]
        .as_deref()
        .unwrap()
        .contains("decode-types.mcap: no telemetry channel found"));

    // Lap rows equal what ingest --json reports, value for value.
    let season = manifest.parent().unwrap();
    let work: Vec<(PathBuf, Option<PathBuf>, PathBuf, PathBuf)> = maps
        .iter()
        .filter(|(f, _)| f.starts_with("oval/") || f.starts_with("gp/"))
        .map(|(f, m)| {
            let (ev, stem) = f.trim_end_matches(".mcap").split_once('/').unwrap();
            (
                season.join(f),
                m.clone(),
                out.join(format!("laps/event={ev}/session={stem}.parquet")),
                out.join(format!("segments/event={ev}/session={stem}.parquet")),
            )
        })
        .collect();
    assert_eq!(work.len(), 12);
    let checked: usize = work
        .par_iter()
        .enumerate()
        .map(|(i, (input, map, laps_file, seg_file))| {
            let df = parquet(laps_file);
            let segs = parquet(seg_file);
            let stem = input.file_stem().unwrap().to_string_lossy().into_owned();
            assert!(strs(&df, "session")
                .iter()
                .all(|s| s.as_deref() == Some(stem.as_str())));
            let lap = i64s(&df, "lap");
            let studied = bools(&df, "studied");
            let mut n = 0;
            for (row, l) in lap.iter().enumerate() {
                if studied[row] != Some(true) {
                    continue;
                }
                let l = l.unwrap();
                let (ing, summary) = ingest(
                    input,
                    map.as_deref(),
                    l,
                    &dir.join(format!("ingest{i}-{l}")),
                );
                let m = &ing["measured"];
                // Every lap of the session: number, kind, completeness, time, length.
                let laps = m["laps"].as_array().unwrap();
                assert_eq!(laps.len(), df.height(), "{}", input.display());
                for (k, jl) in laps.iter().enumerate() {
                    assert_eq!(lap[k], jl["number"].as_i64());
                    assert_eq!(strs(&df, "kind")[k].as_deref(), jl["kind"].as_str());
                    assert_eq!(bools(&df, "complete")[k], jl["complete"].as_bool());
                    assert_eq!(f64s(&df, "lap_time_s")[k], num(&jl["time_s"]));
                    assert_eq!(f64s(&df, "lap_length_m")[k], num(&jl["length_m"]));
                }
                let at = |c: &str| f64s(&df, c)[row];
                assert_eq!(at("measured_s"), num(&m["measured_euler_time_s"]));
                assert_eq!(at("measured_clock_s"), num(&m["measured_clock_time_s"]));
                assert_eq!(at("p1_s"), num(&ing["optimal"]["p1"]["lap_time_s"]));
                assert_eq!(at("p3_s"), num(&ing["optimal"]["p3"]["lap_time_s"]));
                for p in ["c1", "c2", "c3", "r_pos", "r_neg"] {
                    assert_eq!(
                        at(&format!("envelope_{p}")),
                        num(&ing["envelope"]["envelope"][p]),
                        "{p}"
                    );
                }
                assert_eq!(at("kappa"), num(&ing["envelope"]["kappa"]));
                assert_eq!(
                    strs(&df, "envelope_source")[row].as_deref(),
                    ing["envelope"]["source"].as_str()
                );
                assert_eq!(strs(&df, "vehicle")[row].as_deref(), m["vehicle"].as_str());
                assert_eq!(
                    strs(&df, "p1_status")[row].as_deref(),
                    ing["optimal"]["p1"]["solver"]["status"].as_str()
                );
                // The segments of this lap and the top three losses: the summary's.
                let sj = summary["segments"]["segments"].as_array().unwrap();
                let mine: Vec<usize> = (0..segs.height())
                    .filter(|&k| i64s(&segs, "lap")[k] == Some(l))
                    .collect();
                assert_eq!(mine.len(), sj.len());
                for (&k, s) in mine.iter().zip(sj) {
                    assert_eq!(strs(&segs, "segment")[k].as_deref(), s["name"].as_str());
                    assert_eq!(f64s(&segs, "loss_p1_s")[k], num(&s["loss_p1_s"]));
                    assert_eq!(f64s(&segs, "measured_s")[k], num(&s["measured"]["time_s"]));
                    assert_eq!(f64s(&segs, "p3_s")[k], num(&s["p3"]["time_s"]));
                }
                let mut by_loss: Vec<&serde_json::Value> =
                    sj.iter().filter(|s| s["loss_p1_s"].is_number()).collect();
                by_loss.sort_by(|a, b| {
                    num(&b["loss_p1_s"])
                        .unwrap()
                        .total_cmp(&num(&a["loss_p1_s"]).unwrap())
                });
                for (j, s) in by_loss.iter().take(3).enumerate() {
                    assert_eq!(
                        strs(&df, &format!("loss{}_segment", j + 1))[row].as_deref(),
                        s["name"].as_str()
                    );
                    assert_eq!(
                        f64s(&df, &format!("loss{}_s", j + 1))[row],
                        num(&s["loss_p1_s"])
                    );
                }
                // The row's provenance.
                assert_eq!(
                    strs(&df, "lapmcap_version")[row].as_deref(),
                    Some(env!("CARGO_PKG_VERSION"))
                );
                assert_eq!(
                    strs(&df, "options_hash")[row].as_ref().map(String::len),
                    Some(64)
                );
                n += 1;
            }
            assert!(n >= 1, "{}: no lap studied", input.display());
            n
        })
        .sum();
    assert_eq!(checked as u64, laps_studied);

    // A second run writes nothing, still says some failed.
    let t1 = Instant::now();
    let again = batch(&manifest, &out, &[], &[]);
    let second_s = t1.elapsed().as_secs_f64();
    assert_eq!(again.status.code(), Some(1));
    let r2 = json(&again);
    assert_eq!(
        (
            r2["skipped"].as_u64(),
            r2["studied"].as_u64(),
            r2["failed"].as_u64()
        ),
        (Some(14), Some(0), Some(2))
    );
    assert_eq!(files(&out), before, "the second run wrote nothing");
    eprintln!(
        "batch_season: first run {first_s:.2} s, second {second_s:.3} s ({:.2} % of the first)",
        100.0 * second_s / first_s
    );

    // Shards 0..3 of 4, one by one as array tasks: by flag, by Slurm's variables (a
    // 1-based array), by a Kubernetes Indexed Job's index; the same dataset.
    let sharded = dir.join("sharded");
    type Task<'a> = (Vec<&'a str>, Vec<(&'a str, &'a str)>);
    let runs: [Task; 4] = [
        (vec!["--shard", "0/4"], vec![]),
        (vec!["--shard", "1/4"], vec![]),
        (
            vec![],
            vec![
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ],
        ),
        (vec!["--shards", "4"], vec![("JOB_COMPLETION_INDEX", "3")]),
    ];
    let mut seen = 0;
    for (k, (args, env)) in runs.iter().enumerate() {
        let o = batch(&manifest, &sharded, args, env);
        let r = json(&o);
        assert_eq!(r["shard"]["k"].as_u64(), Some(k as u64), "{r}");
        assert_eq!(r["shard"]["n"].as_u64(), Some(4));
        // The two bad files are entries 12 and 13: shards 0 and 1.
        assert_eq!(
            o.status.code(),
            Some(if k < 2 { 1 } else { 0 }),
            "shard {k}"
        );
        seen += r["shard_entries"].as_u64().unwrap();
    }
    assert_eq!(seen, 14);
    let a = files(&out);
    let b = files(&sharded);
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for k in a
        .keys()
        .filter(|k| k.extension().is_some_and(|e| e == "parquet"))
    {
        let (x, y) = (parquet(&out.join(k)), parquet(&sharded.join(k)));
        assert!(x.equals_missing(&y), "{}", k.display());
    }

    // --force redoes a shard's sessions, and only them.
    let o = batch(&manifest, &sharded, &["--shard", "3/4", "--force"], &[]);
    assert_eq!(o.status.code(), Some(0));
    let c = files(&sharded);
    let changed: Vec<&PathBuf> = c.keys().filter(|k| c[*k] != b[*k]).collect();
    // Entries 3, 7, 11: three laps files, three segments files, three records.
    assert_eq!(changed.len(), 9, "{changed:?}");
}

#[test]
fn batch_refuses_bad_shards_naming_the_flag_or_variable() {
    let dir = common::tmp("batch_shards");
    let manifest = dir.join("m.txt");
    std::fs::write(&manifest, "a.mcap\n").unwrap();
    let out = dir.join("ds");
    for (args, env, name) in [
        (vec!["--shard", "4/4"], vec![], "--shard"),
        (vec!["--shard", "two/4"], vec![], "--shard"),
        (
            vec![],
            vec![("SLURM_ARRAY_TASK_ID", "1")],
            "SLURM_ARRAY_TASK_COUNT",
        ),
        (
            vec![],
            vec![
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ],
            "SLURM_ARRAY_TASK_ID",
        ),
        (vec![], vec![("JOB_COMPLETION_INDEX", "0")], "--shards"),
        (
            vec!["--shards", "2"],
            vec![("JOB_COMPLETION_INDEX", "5")],
            "JOB_COMPLETION_INDEX",
        ),
    ] {
        let o = batch(&manifest, &out, &args, &env);
        assert_eq!(o.status.code(), Some(2), "{args:?} {env:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(name) && err.lines().count() == 1,
            "{args:?} {env:?}: {err}"
        );
    }
    assert!(!out.exists(), "nothing written before the shard is known");
    // A missing manifest: exit 2, naming it.
    let o = batch(&dir.join("none.txt"), &out, &[], &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("none.txt"));
}

/// A batch told to stop (`BatchOptions::cancel`, what the Python binding sets on Ctrl-C)
/// studies no lap after it and writes nothing for a session it did not finish: set
/// before the run, no session lands and the run says so as a refusal (exit class 1).
#[test]
fn a_cancelled_batch_writes_nothing_for_unfinished_sessions() {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let dir = common::tmp("batch-cancel");
    let gp = common::repo().join("fixtures/gp.mcap");
    let entries: Vec<lapmcap::batch::Entry> = (0..3)
        .map(|i| lapmcap::batch::Entry {
            line: i + 1,
            index: i,
            path: gp.clone(),
            map: None,
        })
        .collect();
    let opts = lapmcap::batch::BatchOptions {
        study: lapmcap::study::StudyOptions::default(),
        out_dir: dir.join("out"),
        shard: lapmcap::batch::Shard::default(),
        force: false,
        outputs: lapmcap::batch::SessionOutputs::None,
        encoding: lapmcap::outputs::OutputEncoding::Protobuf,
        cancel: Some(Arc::new(AtomicBool::new(true))),
    };
    let e = lapmcap::batch::run_entries(
        &entries,
        Path::new("<test>"),
        &opts,
        &lapmcap::study::NoProgress,
    )
    .unwrap_err();
    assert_eq!(e.exit_code(), 1);
    assert!(e.to_string().contains("0 of 3 sessions landed"), "{e}");
    let written: Vec<_> = walk(&dir.join("out"));
    assert!(written.is_empty(), "{written:?}");
}

fn walk(d: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(d).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
