//! Benchmark of the message decoders on the oval session in its three encodings:
//! `fixtures/oval.mcap` (JSON, canonical map), `fixtures/oval-ros2.mcap` (CDR,
//! `fixtures/maps/ros2.toml`) and `fixtures/oval-protobuf.mcap` (protobuf,
//! `fixtures/maps/protobuf.toml`). Prints, per file, the decode cost per message of the
//! mapped fields (payloads already in memory), and the whole read: MCAP decompression,
//! every message of a mapped topic decoded, the SI series collected. For reference it
//! also times today's JSON ingest read (`ingest::read_telemetry_bytes`) of oval.mcap.
//! Medians over repetitions. Run: `cargo bench --bench decode` (optionally `-- REPS`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use lapmcap::ingest::decode::{ChannelSchema, Decoder, Extractor};
use lapmcap::ingest::{ChannelMap, Signal};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Per topic: the compiled extractor and the signals (with scale/offset) it fills.
struct Topic {
    ex: Extractor,
    signals: Vec<(Signal, f64, f64)>,
}

/// Builds the extractors of `map` for the channels of `data`.
fn topics(data: &[u8], map: &ChannelMap) -> BTreeMap<u16, Topic> {
    let mut by_topic: BTreeMap<&str, Vec<(Signal, &str, f64, f64)>> = BTreeMap::new();
    for (sig, src) in &map.signals {
        by_topic.entry(src.topic.as_str()).or_default().push((
            *sig,
            src.field.as_str(),
            src.scale,
            src.offset,
        ));
    }
    let summary = mcap::Summary::read(data).unwrap().unwrap();
    let mut out = BTreeMap::new();
    for ch in summary.channels.values() {
        let Some(sigs) = by_topic.get(ch.topic.as_str()) else {
            continue;
        };
        let dec = Decoder::new(&ChannelSchema::of(ch)).unwrap();
        let fields: Vec<&str> = sigs.iter().map(|s| s.1).collect();
        out.insert(
            ch.id,
            Topic {
                ex: dec.compile(&fields, None).unwrap(),
                signals: sigs.iter().map(|s| (s.0, s.2, s.3)).collect(),
            },
        );
    }
    out
}

/// The whole read: decompress, decode the mapped channels, collect SI series.
fn read(data: &[u8], topics: &BTreeMap<u16, Topic>) -> BTreeMap<Signal, Vec<(u64, f64)>> {
    let mut series: BTreeMap<Signal, Vec<(u64, f64)>> = BTreeMap::new();
    let mut v = vec![None; 16];
    for m in mcap::MessageStream::new(data).unwrap() {
        let m = m.unwrap();
        let Some(t) = topics.get(&m.channel.id) else {
            continue;
        };
        let v = &mut v[..t.ex.len()];
        t.ex.extract(&m.data, v).unwrap();
        for ((sig, scale, offset), x) in t.signals.iter().zip(v.iter()) {
            if let Some(x) = x {
                series
                    .entry(*sig)
                    .or_default()
                    .push((m.log_time, x * scale + offset));
            }
        }
    }
    series
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let reps: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(15)
        .max(1);
    let cases = [
        ("json", "oval.mcap", None),
        ("cdr", "oval-ros2.mcap", Some("ros2.toml")),
        ("protobuf", "oval-protobuf.mcap", Some("protobuf.toml")),
    ];
    let mut whole = BTreeMap::new();
    for (enc, file, map) in cases {
        let path = repo().join("fixtures").join(file);
        let data = std::fs::read(&path).unwrap();
        let map = match map {
            Some(m) => ChannelMap::from_file(&repo().join("fixtures/maps").join(m)).unwrap(),
            None => ChannelMap::canonical(),
        };
        let topics = topics(&data, &map);
        // Payloads of the mapped channels, in memory.
        let mut payloads: Vec<(u16, Vec<u8>)> = Vec::new();
        for m in mcap::MessageStream::new(&data).unwrap() {
            let m = m.unwrap();
            if topics.contains_key(&m.channel.id) {
                payloads.push((m.channel.id, m.data.to_vec()));
            }
        }
        let bytes: usize = payloads.iter().map(|p| p.1.len()).sum();
        let values: usize = payloads.iter().map(|p| topics[&p.0].ex.len()).sum();
        let mut v = vec![None; 16];
        let mut times = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            for (id, p) in &payloads {
                let ex = &topics[id].ex;
                ex.extract(p, &mut v[..ex.len()]).unwrap();
            }
            times.push(t.elapsed().as_secs_f64());
        }
        let dt = median(times);
        println!(
            "{enc:<8} decode: {:>6} messages, {:>5.0} B/message, {:>4.1} values/message: {:>6.0} ns/message, {:>5.1} ns/value, {:>6.0} MB/s",
            payloads.len(),
            bytes as f64 / payloads.len() as f64,
            values as f64 / payloads.len() as f64,
            dt * 1e9 / payloads.len() as f64,
            dt * 1e9 / values as f64,
            bytes as f64 / dt / 1e6
        );
        let mut times = Vec::new();
        let mut n = 0;
        for _ in 0..reps {
            let t = Instant::now();
            let s = read(&data, &topics);
            times.push(t.elapsed().as_secs_f64());
            n = s.values().map(Vec::len).sum();
        }
        let dt = median(times);
        whole.insert(enc, dt);
        println!(
            "{enc:<8} whole read of {file} ({} kB): {:>6.2} ms ({n} SI samples)",
            data.len() / 1000,
            dt * 1e3
        );
    }
    let path = repo().join("fixtures/oval.mcap");
    let data = std::fs::read(&path).unwrap();
    let mut times = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        let tel = lapmcap::ingest::read_telemetry_bytes(
            Path::new("oval.mcap"),
            &data,
            &ChannelMap::canonical(),
            &|_, _| {},
        )
        .unwrap();
        times.push(t.elapsed().as_secs_f64());
        assert!(tel.t.len() > 1000);
    }
    println!(
        "today's JSON ingest read of oval.mcap (read_telemetry_bytes, with alignment): {:.2} ms",
        median(times) * 1e3
    );
    println!(
        "whole read, relative to JSON: cdr {:.2}x, protobuf {:.2}x",
        whole["cdr"] / whole["json"],
        whole["protobuf"] / whole["json"]
    );
}
