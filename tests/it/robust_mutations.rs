//! 1,000 random truncations and byte flips of a fixture (as written, zstd-chunked, and
//! rewritten without compression, so flips land in the JSON payloads) through the whole
//! `ingest` (read,
//! laps, table, outputs; the envelope given and the solve skipped so each run is fast):
//! none may panic, a failing run leaves no output and no temporary, a run that succeeds
//! leaves exactly its three outputs (issue 14).

use crate::common;

use std::panic::AssertUnwindSafe;

use lapmcap::envelope::EnvelopeRequest;
use lapmcap::numeric::rng::Rng;
use lapmcap::outputs::OutputOptions;
use lapmcap::study::{NoProgress, StudyOptions};

#[test]
fn truncations_and_byte_flips_never_panic_nor_leave_outputs() {
    let dir = common::tmp("mutations");
    let src = std::fs::read(common::repo().join("fixtures/oval.mcap")).unwrap();
    let plain = {
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(&mut buf)
            .unwrap();
        for m in mcap::MessageStream::new(&src).unwrap() {
            w.write(&m.unwrap()).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        buf.into_inner()
    };
    let out_dir = dir.join("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let opts = StudyOptions {
        envelope: EnvelopeRequest {
            given: Some((lapmcap::sim::default_envelope(), "test".into())),
            ..EnvelopeRequest::default()
        },
        solve: false,
        ..StudyOptions::default()
    };
    let out = OutputOptions {
        out_dir: Some(out_dir.clone()),
        ..OutputOptions::default()
    };
    let mut rng = Rng::new(14);
    let (mut ok, mut failed) = (0, 0);
    let mut kinds = std::collections::BTreeMap::<String, usize>::new();
    for k in 0..1000 {
        let base = if k % 4 < 2 { &src } else { &plain };
        let mut x = base.clone();
        if k % 2 == 0 {
            x.truncate(rng.below(base.len()));
        } else {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(x.len());
                x[i] ^= 1 + rng.below(255) as u8;
            }
        }
        let input = dir.join("m.mcap");
        std::fs::write(&input, &x).unwrap();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            lapmcap::outputs::ingest(&input, &opts, &out, &NoProgress)
        }));
        let r = r.unwrap_or_else(|_| panic!("mutation {k} panicked"));
        let mut left: Vec<String> = std::fs::read_dir(&out_dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        match r {
            Ok(_) => {
                ok += 1;
                assert_eq!(
                    left,
                    ["m.lapmcap.mcap", "m.rrd", "m.summary.json"],
                    "mutation {k}: a success leaves its three outputs"
                );
            }
            Err(e) => {
                failed += 1;
                assert!(
                    left.is_empty(),
                    "mutation {k} failed ({e}) but left {left:?}"
                );
                let kind = e.to_string();
                let kind = kind.split(':').nth(1).unwrap_or("").trim().to_string();
                *kinds
                    .entry(format!("exit {}: {kind}", e.exit_code()))
                    .or_default() += 1;
            }
        }
        for f in left {
            let _ = std::fs::remove_file(out_dir.join(f));
        }
    }
    println!("1000 mutations: {ok} studied, {failed} refused");
    for (k, n) in &kinds {
        println!("{n:>5}  {k}");
    }
    assert_eq!(
        std::fs::read(common::repo().join("fixtures/oval.mcap")).unwrap(),
        src
    );
    let _ = std::fs::remove_dir_all(&dir);
}
