//! Hostile MCAP files (issue 14): memory and time bounded by the record limit, not by
//! what a header declares. The files are written by hand here (zstd frames of raw and
//! RLE blocks, so 4 GiB of content costs 131 KB and no allocation), into a temporary
//! directory, never committed:
//! - a zero bomb: a 131 KB zstd chunk declaring 4 GiB of zeros;
//! - a valid file whose chunk holds one 4 GiB message (linear and indexed);
//! - the same message in a chunk that lies about its size (1 MiB declared): the record
//!   limit stops it, the decompressor never writes past the declared size;
//! - a chunk whose stream inflates past its declared size, stopped there.
//!
//! Each must exit 2 with a one-line reason within 2 s and 100 MB peak RSS
//! (`/usr/bin/time -v`) for `ingest` and `inspect`, leaving no output.
//! `camera_file_heap_stays_bounded` (ignored: it writes 2 GB) checks the heap of a large
//! genuine file with a camera channel; `scripts/robust-memory` runs it.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

const GIB: u64 = 1 << 30;
const BLOCK: u64 = 128 << 10;

fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(s.as_bytes());
    v
}

fn record(op: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![op];
    v.extend_from_slice(&(body.len() as u64).to_le_bytes());
    v.extend_from_slice(body);
    v
}

fn header() -> Vec<u8> {
    record(0x01, &[string(""), string("hostile")].concat())
}

fn schema() -> Vec<u8> {
    let data = br#"{"type":"object"}"#;
    let mut b = 1u16.to_le_bytes().to_vec();
    b.extend(string("lapmcap.VehicleTelemetry"));
    b.extend(string("jsonschema"));
    b.extend((data.len() as u32).to_le_bytes());
    b.extend_from_slice(data);
    record(0x03, &b)
}

fn channel() -> Vec<u8> {
    let mut b = 1u16.to_le_bytes().to_vec();
    b.extend(1u16.to_le_bytes());
    b.extend(string("/vehicle/telemetry"));
    b.extend(string("json"));
    b.extend(0u32.to_le_bytes()); // empty metadata map
    record(0x04, &b)
}

/// The start of a message record whose payload is `payload_len` bytes.
fn message_start(payload_len: u64) -> Vec<u8> {
    let mut v = vec![0x05];
    v.extend_from_slice(&(22 + payload_len).to_le_bytes());
    v.extend(1u16.to_le_bytes()); // channel
    v.extend(0u32.to_le_bytes()); // sequence
    v.extend(1u64.to_le_bytes()); // log time
    v.extend(1u64.to_le_bytes()); // publish time
    v
}

/// A zstd frame: `raw` stored as is, then `zeros` zero bytes as RLE blocks.
fn zstd_frame(raw: &[u8], zeros: u64) -> Vec<u8> {
    let mut f = vec![0x28, 0xB5, 0x2F, 0xFD, 0x00, 0x38]; // magic, no content size, 128 KiB window
    let blocks = zeros.div_ceil(BLOCK);
    let head = |size: u64, ty: u64, last: bool| {
        let h = (size << 3) | (ty << 1) | last as u64;
        [h as u8, (h >> 8) as u8, (h >> 16) as u8]
    };
    if !raw.is_empty() {
        f.extend(head(raw.len() as u64, 0, blocks == 0));
        f.extend_from_slice(raw);
    }
    for k in 0..blocks {
        let size = BLOCK.min(zeros - k * BLOCK);
        f.extend(head(size, 1, k + 1 == blocks));
        f.push(0);
    }
    f
}

fn chunk(declared: u64, compression: &str, data: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1u64.to_le_bytes());
    b.extend(1u64.to_le_bytes());
    b.extend(declared.to_le_bytes());
    b.extend(0u32.to_le_bytes()); // no CRC
    b.extend(string(compression));
    b.extend((data.len() as u64).to_le_bytes());
    b.extend_from_slice(data);
    record(0x06, &b)
}

fn footer(summary_start: u64) -> Vec<u8> {
    let mut b = summary_start.to_le_bytes().to_vec();
    b.extend(0u64.to_le_bytes());
    b.extend(0u32.to_le_bytes());
    record(0x02, &b)
}

/// A complete file around one chunk; `indexed` adds a summary with its chunk index.
fn file(chunk_record: &[u8], declared: u64, indexed: bool) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    f.extend(header());
    f.extend(schema());
    f.extend(channel());
    let chunk_start = f.len() as u64;
    f.extend_from_slice(chunk_record);
    let mut mi = 1u16.to_le_bytes().to_vec();
    mi.extend(16u32.to_le_bytes());
    mi.extend(1u64.to_le_bytes());
    mi.extend(0u64.to_le_bytes());
    let message_index = record(0x07, &mi);
    let mi_start = f.len() as u64;
    f.extend(&message_index);
    f.extend(record(0x0F, &0u32.to_le_bytes()));
    let mut summary_start = 0;
    if indexed {
        summary_start = f.len() as u64;
        f.extend(schema());
        f.extend(channel());
        let mut ci = Vec::new();
        ci.extend(1u64.to_le_bytes());
        ci.extend(1u64.to_le_bytes());
        ci.extend(chunk_start.to_le_bytes());
        ci.extend((chunk_record.len() as u64).to_le_bytes());
        ci.extend(10u32.to_le_bytes()); // one (channel, offset) entry
        ci.extend(1u16.to_le_bytes());
        ci.extend(mi_start.to_le_bytes());
        ci.extend((message_index.len() as u64).to_le_bytes());
        ci.extend(string("zstd"));
        ci.extend(((chunk_record.len() - 9) as u64).to_le_bytes());
        ci.extend(declared.to_le_bytes());
        f.extend(record(0x08, &ci));
    }
    f.extend(footer(summary_start));
    f.extend_from_slice(mcap::MAGIC);
    f
}

/// The hostile files, by name.
fn hostile(dir: &Path) -> Vec<(&'static str, PathBuf)> {
    let four = 4 * GIB;
    let msg = message_start(four);
    let cases: Vec<(&'static str, Vec<u8>)> = vec![
        (
            "zero-bomb",
            file(&chunk(four, "zstd", &zstd_frame(&[], four)), four, false),
        ),
        (
            "message-4gib",
            file(
                &chunk(msg.len() as u64 + four, "zstd", &zstd_frame(&msg, four)),
                msg.len() as u64 + four,
                false,
            ),
        ),
        (
            "message-4gib-indexed",
            file(
                &chunk(msg.len() as u64 + four, "zstd", &zstd_frame(&msg, four)),
                msg.len() as u64 + four,
                true,
            ),
        ),
        (
            "message-4gib-lying-chunk",
            file(
                &chunk(1 << 20, "zstd", &zstd_frame(&msg, four)),
                1 << 20,
                false,
            ),
        ),
        (
            "inflates-past-declared",
            file(
                &chunk(1 << 20, "zstd", &zstd_frame(&[], four)),
                1 << 20,
                false,
            ),
        ),
    ];
    cases
        .into_iter()
        .map(|(name, bytes)| {
            let p = dir.join(format!("{name}.mcap"));
            std::fs::write(&p, bytes).unwrap();
            (name, p)
        })
        .collect()
}

/// Exit code, stderr, peak RSS [kB] and wall time [s] of `lapmcap args` under
/// `/usr/bin/time -v`.
fn measured(args: &[&std::ffi::OsStr]) -> (Option<i32>, String, u64, f64) {
    let o = Command::new("/usr/bin/time")
        .arg("-v")
        .arg(common::bin())
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let field = |key: &str| {
        err.lines()
            .find_map(|l| l.trim().strip_prefix(key).map(|v| v.trim().to_string()))
            .unwrap_or_else(|| panic!("no '{key}' in: {err}"))
    };
    let rss: u64 = field("Maximum resident set size (kbytes):")
        .parse()
        .unwrap();
    let wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss):");
    let secs = wall
        .rsplit(':')
        .enumerate()
        .map(|(i, x)| x.parse::<f64>().unwrap() * 60f64.powi(i as i32))
        .sum();
    let own: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("lapmcap"))
        .collect::<Vec<_>>();
    (o.status.code(), own.join("\n"), rss, secs)
}

#[test]
fn hostile_files_exit_2_fast_in_little_memory() {
    if !Path::new("/usr/bin/time").exists() {
        common::skipped(
            "hostile_files_exit_2_fast_in_little_memory",
            "/usr/bin/time not installed",
        );
        return;
    }
    let dir = common::tmp("hostile");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    for (name, path) in hostile(&dir) {
        let size = std::fs::metadata(&path).unwrap().len();
        for cmd in ["ingest", "inspect"] {
            let mut args: Vec<&std::ffi::OsStr> = vec![cmd.as_ref(), path.as_os_str()];
            if cmd == "ingest" {
                args.extend(["--out-dir".as_ref(), out.as_os_str(), "--quiet".as_ref()]);
            }
            let (code, err, rss_kb, secs) = measured(&args);
            println!("{name} ({size} B) {cmd}: exit {code:?}, {rss_kb} kB, {secs:.2} s: {err}");
            assert_eq!(code, Some(2), "{name} {cmd}: {err}");
            assert_eq!(err.lines().count(), 1, "{name} {cmd}: one line: {err}");
            assert!(
                err.contains(&*path.to_string_lossy()),
                "names the file: {err}"
            );
            assert!(rss_kb < 100 * 1024, "{name} {cmd}: peak RSS {rss_kb} kB");
            assert!(secs < 2.0, "{name} {cmd}: {secs} s");
            if name == "inflates-past-declared" {
                // Stopped at the declared 1 MiB.
                assert!(
                    err.contains("the chunk inflates past its declared size of 1 MiB")
                        && err.contains("decompression was stopped there"),
                    "{err}"
                );
            } else {
                assert!(
                    err.contains("above the 256 MiB limit on one record")
                        && err.contains("--max-record-size"),
                    "{name} {cmd}: {err}"
                );
                let what = if name.contains("lying") {
                    "a message of 4.0 GiB"
                } else if name.starts_with("message") {
                    "a chunk that decompresses to 4.0 GiB"
                } else {
                    "a chunk that decompresses to 4 GiB"
                };
                assert!(err.contains(what), "{name} {cmd}: {err}");
            }
        }
        let left: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
        assert!(left.is_empty(), "{name}: no output left: {left:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn max_record_size_flag_lowers_and_raises_the_limit() {
    let gp = common::repo().join("fixtures/gp.mcap");
    let o = Command::new(common::bin())
        .args(["inspect".as_ref(), gp.as_os_str()])
        .args(["--max-record-size", "4K"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("above the 4 KiB limit on one record"), "{err}");
    let o = Command::new(common::bin())
        .args(["inspect".as_ref(), gp.as_os_str()])
        .args(["--max-record-size", "1G"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(common::bin())
        .args(["inspect".as_ref(), gp.as_os_str()])
        .args(["--max-record-size", "lots"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// RssAnon of a running process [kB] (the heap, not the mapped input).
fn rss_anon_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("RssAnon:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// A genuine session with a camera channel: the simulated GP session plus a 1 MiB image
/// every 0.1 s, written until the file reaches `target` bytes.
fn camera_file(path: &Path, target: u64) {
    use lapmcap::sim::{self, SimOptions, SimTrack};
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let session = sim::simulate(
        &track,
        &lapmcap::vehicle::Vehicle::f1_hybrid(),
        &SimOptions::default(),
    )
    .unwrap();
    let tel = dir_tmp_mcap(&session, path);
    let src = std::fs::read(&tel).unwrap();
    let _ = std::fs::remove_file(&tel);
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(f)
        .unwrap();
    let cam = w
        .add_channel(0, "/camera/image", "raw", &Default::default())
        .unwrap();
    let msgs: Vec<_> = mcap::MessageStream::new(&src)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    let (t0, t1) = (msgs[0].log_time, msgs.last().unwrap().log_time);
    let images = target / (1 << 20);
    let step = (t1 - t0) / images.max(1);
    let mut image = vec![0u8; 1 << 20];
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let (mut k, mut next_image) = (0u64, t0);
    let mut ids = std::collections::BTreeMap::new();
    for m in &msgs {
        while next_image <= m.log_time && k < images {
            // Random bytes throughout, so zstd cannot shrink the file below its target.
            for b in image.chunks_exact_mut(8) {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                b.copy_from_slice(&x.to_le_bytes());
            }
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: cam,
                    sequence: k as u32,
                    log_time: next_image,
                    publish_time: next_image,
                },
                &image,
            )
            .unwrap();
            k += 1;
            next_image += step;
        }
        // The telemetry through channels of this writer (ids of the source file mean
        // nothing to it).
        let id = match ids.get(&m.channel.id) {
            Some(id) => *id,
            None => {
                let sid = match &m.channel.schema {
                    Some(sc) => w.add_schema(&sc.name, &sc.encoding, &sc.data).unwrap(),
                    None => 0,
                };
                let id = w
                    .add_channel(
                        sid,
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )
                    .unwrap();
                ids.insert(m.channel.id, id);
                id
            }
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &m.data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn dir_tmp_mcap(session: &lapmcap::sim::Session, path: &Path) -> PathBuf {
    let tel = path.with_extension("telemetry.mcap");
    lapmcap::sim::write::write_mcap(
        &tel,
        session,
        lapmcap::sim::write::Layout::Canonical,
        1_700_000_000_000_000_000,
    )
    .unwrap();
    tel
}

#[test]
#[ignore = "writes a 2 GB file; run by scripts/robust-memory"]
fn camera_file_heap_stays_bounded() {
    let dir = std::env::var_os("LAPMCAP_BIG_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::tmp("camera"));
    let target: u64 = std::env::var("LAPMCAP_BIG_BYTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000_000_000);
    let path = dir.join("camera.mcap");
    camera_file(&path, target);
    let size = std::fs::metadata(&path).unwrap().len();
    for cmd in ["inspect", "ingest"] {
        let mut child = Command::new(common::bin())
            .arg(cmd)
            .arg(&path)
            .args(if cmd == "ingest" {
                vec!["--quiet", "--no-solve"]
            } else {
                vec![]
            })
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut peak = 0;
        let t0 = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if let Some(kb) = rss_anon_kb(child.id()) {
                peak = peak.max(kb);
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let status = child.wait_with_output().unwrap();
        println!(
            "{cmd} of a {size} B camera file: exit {:?}, peak heap (RssAnon) {peak} kB, {:.1} s",
            status.status.code(),
            t0.elapsed().as_secs_f64()
        );
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        assert!(peak < 100 * 1024, "{cmd}: heap {peak} kB");
    }
    for ext in [
        "camera.mcap",
        "camera.lapmcap.mcap",
        "camera.rrd",
        "camera.summary.json",
    ] {
        let _ = std::fs::remove_file(dir.join(ext));
    }
}
