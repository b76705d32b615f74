//! Inputs the fuzzers (and reading the `mcap` crate's parser) found, kept as tests: each
//! file `tests/fuzz-regressions/<target>-<hash>` is replayed through its target and must
//! not panic; the cases below are spelled out with what they once did.

use super::targets;
use crate::common;

#[test]
fn saved_findings_replay_without_panic() {
    let dir = common::repo().join("tests/fuzz-regressions");
    let targets = targets::all();
    let mut n = 0;
    for f in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let name = f.file_name().to_string_lossy().into_owned();
        if name.ends_with(".txt") || name.starts_with('.') {
            continue;
        }
        let t = targets
            .iter()
            .find(|t| name.starts_with(&format!("{}-", t.name)))
            .unwrap_or_else(|| panic!("{name}: no target of that name"));
        let x = std::fs::read(f.path()).unwrap();
        // The replay's CPU time on this thread, not the wall clock: a slow finding (the
        // quadratic VBO header keys) is about the work done, and a loaded machine (CI
        // beside other builds) stretches the wall clock, not the work.
        let (t0, c0) = (std::time::Instant::now(), thread_cpu_s());
        (t.run)(&x);
        let wall = t0.elapsed().as_secs_f64();
        let dt = match (c0, thread_cpu_s()) {
            (Some(a), Some(b)) => b - a,
            _ => wall,
        };
        println!("{name}: {dt:.3} s CPU ({wall:.3} s wall)");
        assert!(dt < 1.0, "{name} takes {dt:.2} s of CPU");
        n += 1;
    }
    println!("{n} saved fuzz findings replayed");
}

/// CPU time of the calling thread [s] (user + system, from /proc/thread-self/stat, in
/// clock ticks of 10 ms); None where that file is not there.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name (in parentheses, which may hold spaces): state is
    // field 3, utime 14 and stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// An attachment record too short for its own header: `mcap::parse_record` slices past
/// its end (a panic); the record walker refuses it as a truncated record.
#[test]
fn short_attachment_record_is_an_error_not_a_panic() {
    let mut f = mcap::MAGIC.to_vec();
    let mut header = vec![0x01];
    header.extend(8u64.to_le_bytes());
    header.extend([0u8; 8]);
    f.extend(header);
    // log_time, create_time, empty name, empty media type, data_len: 32 bytes, no CRC.
    let body = [0u8; 32];
    f.push(0x09);
    f.extend((body.len() as u64).to_le_bytes());
    f.extend(body);
    f.extend(mcap::MAGIC);
    let path = std::path::Path::new("short-attachment.mcap");
    let r =
        lapmcap::ingest::records::walk(path, &f, |_| Ok(lapmcap::ingest::records::Flow::Continue));
    let e = r.expect_err("a truncated attachment is an error");
    assert!(e.to_string().contains("short-attachment.mcap"), "{e}");
    assert_eq!(e.exit_code(), 2);
}

/// A FileDescriptorSet on which prost-reflect 0.16.5 indexes out of bounds while labelling
/// its error (found by the `protobuf` target in its first second): a schema error now.
#[test]
fn malformed_descriptor_set_is_a_schema_error() {
    let x = std::fs::read(common::repo().join("tests/fuzz-regressions/protobuf-371991e615c0f062"))
        .unwrap();
    let (name, schema, _) = targets::unpack(&x);
    let ch = lapmcap::ingest::decode::ChannelSchema {
        topic: "/fuzz",
        message_encoding: "protobuf",
        schema_name: &name,
        schema_encoding: "protobuf",
        schema_data: schema,
    };
    let Err(e) = lapmcap::ingest::decode::Decoder::new(&ch) else {
        panic!("a malformed descriptor set is refused");
    };
    assert!(e.to_string().contains("malformed FileDescriptorSet"), "{e}");
}

/// A track file whose straight is 8.12e51 m long (found by the `toml` target): the grid's
/// node count overflowed `Vec::with_capacity` (a panic, "capacity overflow"); a lap longer
/// than 100 km is now an input error naming the file, before anything is allocated.
#[test]
fn an_astronomical_track_length_is_an_input_error() {
    let dir = common::tmp("fuzz-track-length");
    let p = dir.join("huge.toml");
    std::fs::write(
        &p,
        "name = \"huge\"\n[[segment]]\nkind = \"straight\"\nlength_m = 812e49\n\
         [[segment]]\nkind = \"arc\"\nradius_m = 100.0\nangle_deg = 360.0\ntransition_m = 0.0\n",
    )
    .unwrap();
    let e = lapmcap::sim::SimTrack::load(&p).expect_err("refused");
    assert_eq!(e.exit_code(), 2);
    let msg = e.to_string();
    assert!(
        msg.contains("huge.toml") && msg.contains("at most 100 km"),
        "{msg}"
    );
}
