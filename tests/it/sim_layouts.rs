//! `simulate --layout ros2|protobuf` (issue 10): lapmcap's own ROS 2 and protobuf
//! writers give message payloads byte-identical to the official Python writers' for the
//! same samples (fixtures/oval-ros2.mcap, fixtures/oval-protobuf.mcap; protobuf up to
//! the -0.0 values that only the Python writer puts on the wire), and the official
//! Python readers (mcap-ros2-support, mcap-protobuf-support) decode every message of
//! the files lapmcap writes, with the values lapmcap's decoders read.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::ingest::decode::{ChannelSchema, Decoder};
use lapmcap::ingest::ChannelMap;

/// `lapmcap simulate` of the oval fixtures' session in `layout`.
fn simulate(dir: &Path, layout: &str) -> PathBuf {
    let out = dir.join(format!("oval-{layout}.mcap"));
    let st = Command::new(common::bin())
        .args(["simulate", "--track"])
        .arg(common::repo().join("fixtures/tracks/oval.toml"))
        .args(["--laps", "2", "--seed", "3", "--layout", layout, "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(String::from_utf8_lossy(&st.stdout).contains(&format!("{layout} layout")));
    out
}

/// topic → [(log time, payload)].
fn payloads(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let data = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    out
}

#[test]
fn rust_layouts_match_the_python_writers_byte_for_byte() {
    let dir = common::tmp("sim_layouts_bytes");
    for (layout, fixture) in [
        ("ros2", "oval-ros2.mcap"),
        ("protobuf", "oval-protobuf.mcap"),
    ] {
        let ours_path = simulate(&dir, layout);
        let theirs_path = common::repo().join("fixtures").join(fixture);
        let ours = payloads(&ours_path);
        let theirs = payloads(&theirs_path);
        assert_eq!(
            ours.keys().collect::<Vec<_>>(),
            theirs.keys().collect::<Vec<_>>(),
            "{layout}: topics"
        );
        let decoders = all_leaves(&theirs_path);
        for (topic, msgs) in &ours {
            let other = &theirs[topic];
            assert_eq!(msgs.len(), other.len(), "{layout} {topic}: message count");
            let (ex, n) = &decoders[topic];
            let mut differ = 0;
            for (a, b) in msgs.iter().zip(other) {
                assert_eq!(a.0, b.0, "{layout} {topic}: log time");
                if a.1 == b.1 {
                    continue;
                }
                differ += 1;
                // Both decode to the same numbers; the bytes differ only where the value
                // is -0.0, which the Python protobuf writer puts on the wire and
                // prost-reflect leaves off (it reads back as 0.0 either way).
                let (mut va, mut vb) = (vec![None; *n], vec![None; *n]);
                ex.extract(&a.1, &mut va).unwrap();
                ex.extract(&b.1, &mut vb).unwrap();
                assert_eq!(va, vb, "{layout} {topic} at {}", a.0);
                let neg_zero = vb
                    .iter()
                    .flatten()
                    .any(|x| *x == 0.0 && x.is_sign_negative());
                assert!(
                    layout == "protobuf" && neg_zero,
                    "{layout} {topic} at {}: payload differs:\n  lapmcap {:02x?}\n  python  {:02x?}",
                    a.0,
                    a.1,
                    b.1
                );
            }
            println!(
                "{layout:<8} {topic:<48} {:>5} payloads, {:>5} byte-identical to the Python writer's, the others differ by -0.0 only",
                msgs.len(),
                msgs.len() - differ
            );
        }
    }
}

/// topic → (extractor of every leaf, number of leaves).
fn all_leaves(path: &Path) -> BTreeMap<String, (lapmcap::ingest::decode::Extractor, usize)> {
    let data = std::fs::read(path).unwrap();
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone()).or_insert_with(|| {
            let dec = Decoder::new(&ChannelSchema::of(&m.channel)).unwrap();
            let leaves: Vec<String> = dec.leaves().iter().map(|l| l.first_element()).collect();
            let paths: Vec<&str> = leaves.iter().map(String::as_str).collect();
            (dec.compile(&paths, None).unwrap(), paths.len())
        });
    }
    out
}

/// Reads a file with the official Python decoders: per topic, the message count, the
/// number of messages whose stamp differs from the log time, and the sum of one field.
const PY_READ: &str = r#"
import json, sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2
from mcap_protobuf.decoder import DecoderFactory as Proto

def stamp_ns(m):
    h = getattr(m, "header", None)
    if h is not None:
        return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec
    return m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos

fields = json.loads(sys.argv[2])
out = {}
with open(sys.argv[1], "rb") as f:
    for schema, ch, msg, dec in make_reader(f, decoder_factories=[Ros2(), Proto()]).iter_decoded_messages():
        o = out.setdefault(ch.topic, {"count": 0, "stamp_mismatch": 0, "sum": 0.0})
        o["count"] += 1
        o["stamp_mismatch"] += int(stamp_ns(dec) != msg.log_time)
        v = dec
        for p in fields[ch.topic].split("."):
            v = v[int(p)] if p.isdigit() else getattr(v, p)
        o["sum"] += float(v)
print(json.dumps(out))
"#;

#[test]
fn python_readers_decode_the_rust_layouts() {
    let Some(py) = common::python("python_readers_decode_the_rust_layouts") else {
        return;
    };
    let dir = common::tmp("sim_layouts_python");
    for (layout, map) in [("ros2", "ros2.toml"), ("protobuf", "protobuf.toml")] {
        let file = simulate(&dir, layout);
        let map = ChannelMap::from_file(&common::repo().join("fixtures/maps").join(map)).unwrap();
        // One mapped field per topic, summed by Python and by lapmcap.
        let mut fields: BTreeMap<String, String> = BTreeMap::new();
        for src in map.signals.values() {
            fields
                .entry(src.topic.clone())
                .or_insert_with(|| src.field.clone());
        }
        for topic in payloads(&file).keys() {
            fields
                .entry(topic.clone())
                .or_insert_with(|| "header.stamp.sec".into());
        }
        let out = Command::new(&py)
            .args(["-c", PY_READ])
            .arg(&file)
            .arg(serde_json::to_string(&fields).unwrap())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let data = std::fs::read(&file).unwrap();
        let mut ours: BTreeMap<String, (u64, f64)> = BTreeMap::new();
        let mut ex = BTreeMap::new();
        for m in mcap::MessageStream::new(&data).unwrap() {
            let m = m.unwrap();
            let e = ex.entry(m.channel.id).or_insert_with(|| {
                Decoder::new(&ChannelSchema::of(&m.channel))
                    .unwrap()
                    .compile(&[fields[&m.channel.topic].as_str()], None)
                    .unwrap()
            });
            let mut v = [None];
            e.extract(&m.data, &mut v).unwrap();
            let o = ours.entry(m.channel.topic.clone()).or_default();
            o.0 += 1;
            o.1 += v[0].unwrap();
        }
        for (topic, (n, sum)) in &ours {
            let g = &got[topic];
            assert_eq!(g["count"].as_u64(), Some(*n), "{layout} {topic}");
            assert_eq!(g["stamp_mismatch"].as_u64(), Some(0), "{layout} {topic}");
            // The same numbers summed in the same order.
            assert_eq!(
                g["sum"].as_f64(),
                Some(*sum),
                "{layout} {topic} {}",
                fields[topic]
            );
            println!(
                "{layout:<8} {topic:<48} {n:>5} messages decoded by Python, sum of {} agrees",
                fields[topic]
            );
        }
    }
}
