//! Benchmarks (divan) of the message decoders on the oval session in its three encodings:
//! `fixtures/oval.mcap` (JSON, canonical map), `fixtures/oval-ros2.mcap` (CDR,
//! `fixtures/maps/ros2.toml`) and `fixtures/oval-protobuf.mcap` (protobuf,
//! `fixtures/maps/protobuf.toml`). `decode`: the mapped fields of every message of a mapped
//! channel, payloads already in memory (counted per message); `read`: the whole ingest
//! read (`ingest::read_telemetry_bytes`: decompression, decoding, SI series, alignment).
//! Run: `cargo bench --bench decode`.

use std::path::{Path, PathBuf};

use divan::counter::ItemsCount;
use divan::Bencher;

use lapmcap::ingest::decode::{ChannelSchema, Decoder, Extractor};
use lapmcap::ingest::{read_telemetry_bytes, ChannelMap};

fn main() {
    divan::main();
}

const ENCODINGS: [&str; 3] = ["json", "cdr", "protobuf"];

/// The fixture of an encoding and its map.
fn case(enc: &str) -> (Vec<u8>, ChannelMap) {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (file, map) = match enc {
        "json" => ("oval.mcap", None),
        "cdr" => ("oval-ros2.mcap", Some("ros2.toml")),
        _ => ("oval-protobuf.mcap", Some("protobuf.toml")),
    };
    let data = std::fs::read(repo.join("fixtures").join(file)).expect("fixture");
    let map = match map {
        Some(m) => ChannelMap::from_file(&repo.join("fixtures/maps").join(m)).expect("map"),
        None => ChannelMap::canonical(),
    };
    (data, map)
}

/// The mapped messages' payloads, each with the extractor of its channel's fields.
fn payloads(data: &[u8], map: &ChannelMap) -> Vec<(std::rc::Rc<Extractor>, Vec<u8>)> {
    let mut extractors = std::collections::BTreeMap::new();
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(data).expect("mcap") {
        let m = m.expect("message");
        let fields: Vec<&str> = map
            .signals
            .values()
            .filter(|s| s.topic == m.channel.topic)
            .map(|s| s.field.as_str())
            .collect();
        if fields.is_empty() {
            continue;
        }
        let ex = extractors
            .entry(m.channel.id)
            .or_insert_with(|| {
                let d = Decoder::new(&ChannelSchema::of(&m.channel)).expect("decoder");
                std::rc::Rc::new(d.compile(&fields, None).expect("paths"))
            })
            .clone();
        out.push((ex, m.data.to_vec()));
    }
    out
}

#[divan::bench(args = ENCODINGS)]
fn decode(bencher: Bencher, enc: &str) {
    let (data, map) = case(enc);
    let msgs = payloads(&data, &map);
    let mut v = vec![None; 16];
    bencher
        .counter(ItemsCount::new(msgs.len()))
        .bench_local(|| {
            for (ex, p) in &msgs {
                ex.extract(p, &mut v[..ex.len()]).expect("decode");
            }
        });
}

#[divan::bench(args = ENCODINGS)]
fn read(bencher: Bencher, enc: &str) {
    let (data, map) = case(enc);
    bencher.bench(|| read_telemetry_bytes(Path::new(enc), &data, &map, &|_, _| {}).expect("read"));
}
