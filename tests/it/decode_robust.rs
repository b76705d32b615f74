//! Decoder robustness (issues 10 and 14): every truncation and thousands of random byte
//! flips and overwrites of real payloads (the Python-written ROS 2, protobuf and type
//! fixtures, the canonical JSON) decode or fail with a payload error whose offset lies
//! in the message, never a panic; a truncated CDR message whose last field is wanted
//! always fails; hostile lengths fail at once at their offset; the MCAP conformance
//! files scan with a decoder (or a clear unknown-encoding error) for every channel.

use std::path::Path;

use crate::common;

use std::collections::BTreeMap;

use lapmcap::ingest::decode::{json, ChannelSchema, DecodeError, Decoder, Encoding, Extractor};

use lapmcap::numeric::rng::Rng;

/// A channel's decoder with every leaf of its schema compiled, and some of its payloads.
struct Channel {
    topic: String,
    encoding: Encoding,
    ex: Extractor,
    payloads: Vec<Vec<u8>>,
    seen: usize,
}

fn channels(file: &str, per_channel: usize) -> Vec<Channel> {
    let data = std::fs::read(common::repo().join("fixtures").join(file)).unwrap();
    let mut by_topic: BTreeMap<String, Channel> = BTreeMap::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        let c = by_topic.entry(m.channel.topic.clone()).or_insert_with(|| {
            let dec = Decoder::new(&ChannelSchema::of(&m.channel)).unwrap();
            let leaves: Vec<String> = if dec.encoding() == Encoding::Json {
                json::leaves_of_message(&m.data)
                    .unwrap()
                    .iter()
                    .map(|l| l.first_element())
                    .collect()
            } else {
                dec.leaves().iter().map(|l| l.first_element()).collect()
            };
            let paths: Vec<&str> = leaves.iter().map(String::as_str).collect();
            Channel {
                topic: m.channel.topic.clone(),
                encoding: dec.encoding(),
                ex: dec.compile(&paths, None).unwrap(),
                payloads: Vec::new(),
                seen: 0,
            }
        });
        // Spread the sample over the file: the first three, then every 97th message.
        if c.payloads.len() < per_channel && (c.seen < 3 || c.seen % 97 == 0) {
            c.payloads.push(m.data.to_vec());
        }
        c.seen += 1;
    }
    by_topic.into_values().collect()
}

/// Decodes a mutated payload; an error must be a payload error inside the message.
fn check(c: &Channel, data: &[u8]) -> bool {
    let mut v = vec![None; c.ex.len()];
    match c.ex.extract(data, &mut v) {
        Ok(_) => true,
        Err(DecodeError::Payload { topic, offset, msg }) => {
            assert_eq!(topic, c.topic);
            assert!(
                offset <= data.len(),
                "{topic}: offset {offset} beyond {} bytes: {msg}",
                data.len()
            );
            false
        }
        Err(e) => panic!("{}: not a payload error: {e}", c.topic),
    }
}

#[test]
fn truncations_and_byte_flips_never_panic() {
    let mut rng = Rng::new(0x5eed_1234_abcd_0001);
    let mut tally: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for file in [
        "oval-ros2.mcap",
        "oval-protobuf.mcap",
        "decode-types.mcap",
        "oval.mcap",
    ] {
        for c in channels(file, 12) {
            for p in &c.payloads {
                assert!(check(&c, p), "{} decodes unmutated", c.topic);
                let entry = tally.entry(file).or_default();
                for len in 0..p.len() {
                    let ok = check(&c, &p[..len]);
                    // Every leaf is wanted, the last field of each ROS type included.
                    if c.encoding == Encoding::Cdr {
                        assert!(
                            !ok,
                            "{}: truncation to {len} of {} bytes decoded",
                            c.topic,
                            p.len()
                        );
                    }
                    entry.0 += 1;
                    entry.1 += usize::from(!ok);
                }
                for _ in 0..1000 {
                    let mut q = p.clone();
                    if q.is_empty() {
                        break;
                    }
                    match rng.below(3) {
                        0 => {
                            let i = rng.below(q.len());
                            q[i] ^= 1 + rng.below(255) as u8;
                        }
                        1 => {
                            // A run of 0xff: huge lengths and counts.
                            let i = rng.below(q.len());
                            for b in q.iter_mut().skip(i).take(4) {
                                *b = 0xff;
                            }
                        }
                        _ => {
                            let i = rng.below(q.len());
                            q.truncate(i);
                            q.extend((0..rng.below(8)).map(|_| rng.next_u64() as u8));
                        }
                    }
                    let ok = check(&c, &q);
                    entry.0 += 1;
                    entry.1 += usize::from(!ok);
                }
            }
        }
    }
    for (file, (n, failed)) in &tally {
        println!(
            "{file:<20} {n:>7} mutated payloads decoded, {failed:>7} rejected with a payload error"
        );
    }
    assert!(tally.values().map(|t| t.0).sum::<usize>() > 150_000);
}

fn one_channel(
    topic: &str,
    enc: &str,
    name: &str,
    schema_enc: &str,
    schema: &[u8],
    fields: &[&str],
) -> Extractor {
    let ch = ChannelSchema {
        topic,
        message_encoding: enc,
        schema_name: name,
        schema_encoding: schema_enc,
        schema_data: schema,
    };
    Decoder::new(&ch).unwrap().compile(fields, None).unwrap()
}

fn payload_error(ex: &Extractor, data: &[u8]) -> (usize, String) {
    let mut v = vec![None; ex.len()];
    match ex.extract(data, &mut v) {
        Err(DecodeError::Payload { offset, msg, .. }) => (offset, msg),
        other => panic!("expected a payload error, got {other:?}"),
    }
}

#[test]
fn hostile_lengths_fail_at_their_offset() {
    let ex = one_channel(
        "/h",
        "cdr",
        "a/B",
        "ros2msg",
        b"float64[] v\nstring s\nfloat64 after\n",
        &["after"],
    );
    // A sequence of 4 294 967 280 doubles in a 12-byte message.
    let (at, msg) = payload_error(&ex, &[0, 1, 0, 0, 0xf0, 0xff, 0xff, 0xff, 1, 2, 3, 4]);
    assert_eq!(at, 8, "{msg}");
    assert!(
        msg.contains("4294967280 array elements cannot fit in the 4 bytes left"),
        "{msg}"
    );
    // A string of 4 GiB.
    let (at, msg) = payload_error(&ex, &[0, 1, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, 0]);
    assert_eq!(at, 12, "{msg}");
    assert!(msg.contains("string needs 4294967295 bytes"), "{msg}");
    // Big endian: count 1, then a double aligned to 8 after the header.
    let mut be = vec![0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0];
    be.extend(1.5f64.to_be_bytes());
    be.extend([0, 0, 0, 1, 0, 0, 0, 0]); // "" (NUL only) and padding to 8
    be.extend((-2.25f64).to_be_bytes());
    let mut v = vec![None];
    ex.extract(&be, &mut v).unwrap();
    assert_eq!(v, [Some(-2.25)]);
    // Found by the mutation test: a fixed array whose room was checked before its
    // alignment padding (it then set the cursor past the end, and the next read panicked).
    let ex2 = one_channel(
        "/h2",
        "cdr",
        "a/C",
        "ros2msg",
        b"uint8 a\nfloat64[2] v\nuint8 b\n",
        &["v.0", "b"],
    );
    let (at, msg) = payload_error(
        &ex2,
        &[
            0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        ],
    );
    assert!(
        at == 12 && msg.contains("array needs 16 bytes, the message has 9 left"),
        "{at} {msg}"
    );
    let (at, msg) = payload_error(&ex, &[0, 3, 0, 0]);
    assert!(at == 0 && msg.contains("PL_CDR"), "{msg}");
    let (at, msg) = payload_error(&ex, &[0, 1]);
    assert!(
        at == 0 && msg.contains("shorter than the 4-byte CDR header"),
        "{msg}"
    );

    // The plan reads nothing after the last wanted field: the IMU's stamp decodes from
    // the first 12 bytes, and the frame id's length is the first read past them.
    let data = std::fs::read(common::repo().join("fixtures/oval-ros2.mcap")).unwrap();
    let m = mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == "/imu/data")
        .unwrap();
    let dec = Decoder::new(&ChannelSchema::of(&m.channel)).unwrap();
    let ex = dec
        .compile(&["header.stamp.nanosec"], Some("header.stamp"))
        .unwrap();
    let mut v = [None];
    let t = ex.extract(&m.data[..12], &mut v).unwrap();
    assert_eq!(
        (v[0], t),
        (
            Some((m.log_time % 1_000_000_000) as f64),
            Some(m.log_time as i64)
        )
    );
    let ex = dec.compile(&["orientation.x"], None).unwrap();
    let (at, msg) = payload_error(&ex, &m.data[..12]);
    assert!(
        at == 12 && msg.contains("string length needs 4 bytes"),
        "{at} {msg}"
    );

    // Protobuf: google.protobuf.Timestamp from the well-known types.
    let fds = timestamp_descriptor_set();
    let ex = one_channel(
        "/p",
        "protobuf",
        "google.protobuf.Timestamp",
        "protobuf",
        &fds,
        &["seconds", "nanos"],
    );
    let mut v = vec![None; 2];
    ex.extract(&[0x08, 0x96, 0x01, 0x10, 0x07], &mut v).unwrap();
    assert_eq!(v, [Some(150.0), Some(7.0)]);
    // A 2^42-byte length-delimited field 3 (unknown) in a 9-byte message.
    let (at, msg) = payload_error(&ex, &[0x1a, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x01, 0x00]);
    assert!(
        at == 1 && msg.contains("length 4398046511104 runs past"),
        "{at} {msg}"
    );
    let (at, msg) = payload_error(&ex, &[0x08, 0x96, 0x01, 0x09, 1, 2, 3, 4, 5, 6, 7, 8]);
    assert!(
        at == 3 && msg.contains("wire type 1, its schema type is int64"),
        "{at} {msg}"
    );
    let (at, msg) = payload_error(&ex, &[0x08, 0x96]);
    assert!(at == 1 && msg.contains("varint runs past"), "{at} {msg}");
    let (at, msg) = payload_error(&ex, &[0x08, 0x01, 0x00]);
    assert!(
        at == 2 && msg.contains("invalid field number 0"),
        "{at} {msg}"
    );
    let (at, msg) = payload_error(
        &ex,
        &[
            0x08, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f,
        ],
    );
    assert!(at == 1 && msg.contains("longer than 64 bits"), "{at} {msg}");
}

/// A FileDescriptorSet with google/protobuf/timestamp.proto, from the fixture's schema.
fn timestamp_descriptor_set() -> Vec<u8> {
    let data = std::fs::read(common::repo().join("fixtures/oval-protobuf.mcap")).unwrap();
    let m = mcap::MessageStream::new(&data)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    m.channel.schema.as_ref().unwrap().data.to_vec()
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn conformance_files_scan_with_decoders(shared: &Path) {
    let mut files = Vec::new();
    for d in std::fs::read_dir(shared.join("data/mcap-conformance")).unwrap() {
        let d = d.unwrap().path();
        if d.is_dir() {
            for f in std::fs::read_dir(&d).unwrap() {
                let f = f.unwrap().path();
                if f.extension().is_some_and(|e| e == "mcap") {
                    files.push(f);
                }
            }
        }
    }
    files.sort();
    assert!(files.len() > 50);
    let mut outcome: BTreeMap<String, usize> = BTreeMap::new();
    for f in &files {
        let data = std::fs::read(f).unwrap();
        let Ok(stream) = mcap::MessageStream::new(&data) else {
            continue;
        };
        for m in stream {
            let Ok(m) = m else {
                break; // the reader's own errors are foundation.rs's business
            };
            let key = match Decoder::new(&ChannelSchema::of(&m.channel)) {
                Ok(dec) => {
                    let leaves: Vec<String> =
                        dec.leaves().iter().map(|l| l.first_element()).collect();
                    let paths: Vec<&str> = leaves.iter().map(String::as_str).collect();
                    let ex = dec.compile(&paths, None).unwrap();
                    let mut v = vec![None; ex.len()];
                    match ex.extract(&m.data, &mut v) {
                        Ok(_) => format!("{:?} decoded", dec.encoding()),
                        Err(e) => format!("{:?} payload error: {e}", dec.encoding()),
                    }
                }
                Err(e @ DecodeError::UnknownEncoding { .. }) => {
                    assert!(e
                        .to_string()
                        .contains(&format!("channel {}:", m.channel.topic)));
                    format!("skipped: {e}")
                }
                Err(e) => format!("schema error: {e}"),
            };
            *outcome.entry(key).or_default() += 1;
        }
    }
    for (k, n) in &outcome {
        println!("{n:>6} messages: {k}");
    }
    assert!(outcome.values().sum::<usize>() > 1000);
}
