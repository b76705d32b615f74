//! `<stem>.lapmcap.mcap`: a faithful copy of the input (every schema, channel, message with
//! the same bytes, times and sequence, attachment and metadata record, ids kept) plus
//! lapmcap's channels under `/lapmcap/...`: the measured lap on the grid, Problems 1 and 3,
//! their deltas, the envelope and one summary message. Protobuf by default (the
//! FileDescriptorSet of `schemas/lapmcap.proto` in each schema record), or JSON with the
//! JSON Schemas of `schemas/`. Chunked, zstd-compressed, with summary and indexes; written
//! atomically.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use serde::Serialize;

use crate::atomic::Staged;
use crate::error::{Error, Result};
use crate::ingest::records::{self, Flow};
use crate::ocp::Solution;
pub use crate::schema::OutputEncoding;
use crate::study::{Deltas, Study};

/// Generated protobuf types of `schemas/lapmcap.proto`.
#[allow(clippy::all)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/lapmcap.rs"));
}

/// The FileDescriptorSet of `schemas/lapmcap.proto` (serialized).
pub const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/lapmcap_fds.bin"));

/// JSON Schemas of the output messages (for `--output-encoding json`).
pub const JSON_SCHEMAS: [(&str, &str); 4] = [
    (
        "lapmcap.LapNode",
        include_str!("../../schemas/lapmcap.LapNode.json"),
    ),
    (
        "lapmcap.DeltaNode",
        include_str!("../../schemas/lapmcap.DeltaNode.json"),
    ),
    (
        "lapmcap.Envelope",
        include_str!("../../schemas/lapmcap.Envelope.json"),
    ),
    (
        "lapmcap.Summary",
        include_str!("../../schemas/lapmcap.Summary.json"),
    ),
];

/// What was written.
#[derive(Debug, Clone, Default, Serialize)]
pub struct McapWriteStats {
    pub copied_messages: u64,
    pub copied_attachments: u64,
    pub copied_metadata: u64,
    pub lapmcap_messages: u64,
}

/// The measured lap as LapNode messages.
pub fn measured_nodes(study: &Study, derived: &Deltas) -> Vec<pb::LapNode> {
    let t = &study.table;
    (0..t.n())
        .map(|k| pb::LapNode {
            s_m: t.s_m[k],
            t_s: derived.t_measured[k],
            v_mps: t.v_mps[k],
            a_lat_mps2: t.a_lat_mps2[k],
            a_p_mps2: t.a_p_mps2[k],
            a_p_pos_mps2: t.a_p_mps2[k].max(0.0),
            a_p_neg_mps2: t.a_p_mps2[k].min(0.0),
            gamma_1pm: t.gamma_1pm[k],
            grip_limited: t.grip_limited[k],
            throttle: Some(t.throttle[k]),
            ..Default::default()
        })
        .collect()
}

/// An optimal lap as LapNode messages.
pub fn optimal_nodes(study: &Study, sol: &Solution, t_opt: &[f64]) -> Vec<pb::LapNode> {
    let at = |v: &Option<Vec<f64>>, k: usize| v.as_ref().and_then(|v| v.get(k).copied());
    (0..sol.v_mps.len())
        .map(|k| {
            let ap = sol.a_p_mps2[k];
            pb::LapNode {
                s_m: sol.s_m[k],
                t_s: t_opt.get(k).copied().unwrap_or_default(),
                v_mps: sol.v_mps[k],
                a_lat_mps2: sol.a_lat_mps2[k],
                a_p_mps2: ap,
                a_p_pos_mps2: at(&sol.a_p_pos_mps2, k).unwrap_or(ap.max(0.0)),
                a_p_neg_mps2: at(&sol.a_p_neg_mps2, k).unwrap_or(ap.min(0.0)),
                gamma_1pm: study.table.gamma_1pm.get(k).copied().unwrap_or_default(),
                grip_limited: sol.grip_limited[k],
                throttle: None,
                engine_power_w: sol.engine_power_w.get(k).copied(),
                mguk_power_w: at(&sol.mguk_power_w, k),
                mguh_power_w: at(&sol.mguh_power_w, k),
                brake_power_w: sol.brake_power_w.get(k).copied(),
                battery_power_w: at(&sol.battery_power_w, k),
                fuel_power_w: at(&sol.fuel_power_w, k),
                battery_energy_j: at(&sol.batt_energy_j, k),
                fuel_energy_j: at(&sol.fuel_energy_j, k),
            }
        })
        .collect()
}

fn solver_stats(s: &Solution) -> pb::SolverStats {
    pb::SolverStats {
        status: s.solver.status.clone(),
        iterations: s.solver.iterations,
        build_time_s: s.solver.build_time_s,
        solve_time_s: s.solver.solve_time_s,
        max_relaxation_gap: s.solver.max_relaxation_gap,
        stages: s.stages.len() as u32,
    }
}

/// The envelope message.
pub fn envelope_msg(study: &Study) -> pb::Envelope {
    let c = &study.envelope;
    let e = &c.envelope;
    pb::Envelope {
        c1: e.c1,
        c2: e.c2,
        c3: e.c3,
        r_pos: e.r_pos,
        r_neg: e.r_neg,
        source: c.source.clone(),
        kappa: c.kappa,
        fit_points: c.fit.as_ref().map_or(0, |f| f.n_points as u32),
        fit_objective: c.fit.as_ref().map_or(0.0, |f| f.objective),
        fit_rms_distance: c.fit.as_ref().map_or(0.0, |f| f.rms_distance),
        fit_iterations: c.fit.as_ref().map_or(0, |f| f.iterations as u32),
        rho: e.rho,
        fit_converged: c.fit.as_ref().is_some_and(|f| f.converged),
    }
}

/// The summary message.
pub fn summary_msg(study: &Study) -> pb::Summary {
    let (t, derived) = (&study.table, &study.deltas);
    let optimal = study.optimal.as_ref();
    let (m1, lo1, hi1) = derived
        .p1
        .as_ref()
        .map_or((0.0, 0.0, 0.0), |d| d.dv_stats());
    let (m3, lo3, hi3) = derived
        .p3
        .as_ref()
        .map_or((0.0, 0.0, 0.0), |d| d.dv_stats());
    pb::Summary {
        input: study.input.display().to_string(),
        lap: study.lap.number,
        lap_length_m: t.lap_length_m,
        ds_m: t.ds,
        nodes: t.n() as u32,
        measured_lap_time_s: t.euler_time_s,
        measured_clock_time_s: t.clock_time_s,
        p1_lap_time_s: optimal.map_or(0.0, |o| o.p1.lap_time_s),
        p3_lap_time_s: optimal.map_or(0.0, |o| o.p3.lap_time_s),
        p1: optimal.map(|o| solver_stats(&o.p1)),
        p3: optimal.map(|o| solver_stats(&o.p3)),
        dv_p1_mean_mps: m1,
        dv_p1_min_mps: lo1,
        dv_p1_max_mps: hi1,
        dv_p3_mean_mps: m3,
        dv_p3_min_mps: lo3,
        dv_p3_max_mps: hi3,
        curvature_source: t.curvature.source.to_string(),
        vehicle: study.vehicle.name.clone(),
    }
}

struct OwnChannels {
    encoding: OutputEncoding,
    ids: BTreeMap<&'static str, u16>,
}

fn encode<M: prost::Message + Serialize>(enc: OutputEncoding, m: &M) -> Result<Vec<u8>> {
    match enc {
        OutputEncoding::Protobuf => Ok(m.encode_to_vec()),
        OutputEncoding::Json => serde_json::to_vec(m)
            .map_err(|e| Error::model("lapmcap message", format!("not encodable as JSON: {e}"))),
    }
}

/// Writes `<stem>.lapmcap.mcap` for `study` to `out`, copying `input_data` (the input
/// file's bytes) record for record.
pub fn write_lapmcap(
    out: &Path,
    input_data: &[u8],
    study: &Study,
    encoding: OutputEncoding,
) -> Result<McapWriteStats> {
    let (staged, stats) = stage_lapmcap(out, input_data, study, encoding)?;
    staged.commit()?;
    Ok(stats)
}

/// [`write_lapmcap`], staged: complete but not yet visible under `out`.
pub fn stage_lapmcap(
    out: &Path,
    input_data: &[u8],
    study: &Study,
    encoding: OutputEncoding,
) -> Result<(Staged, McapWriteStats)> {
    let input = study.input.as_path();
    let derived = &study.deltas;
    crate::atomic::stage(out, |file| {
        let out_err = |e: mcap::McapError| Error::mcap_write(out, e);
        // The input's header profile is kept.
        let mut profile = String::new();
        records::walk(input, input_data, |r| {
            if let mcap::records::Record::Header(h) = r.record {
                profile = h.profile;
            }
            Ok(Flow::Stop)
        })?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile(profile)
            .library(concat!("lapmcap ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(out_err)?;
        let mut stats = McapWriteStats::default();
        let (mut max_schema, mut max_channel) = (0u16, 0u16);
        records::walk(input, input_data, |rec| {
            use mcap::records::Record;
            match rec.record {
                Record::Schema { header, data } => {
                    max_schema = max_schema.max(header.id);
                    w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                        .map_err(out_err)?;
                }
                Record::Channel(c) => {
                    max_channel = max_channel.max(c.id);
                    w.add_channel_with_id(
                        c.id,
                        c.schema_id,
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .map_err(out_err)?;
                }
                Record::Message { header, data } => {
                    w.write_to_known_channel(&header, &data).map_err(out_err)?;
                    stats.copied_messages += 1;
                }
                Record::Attachment { header, data, .. } => {
                    w.attach(&mcap::Attachment {
                        log_time: header.log_time,
                        create_time: header.create_time,
                        name: header.name,
                        media_type: header.media_type,
                        data,
                    })
                    .map_err(out_err)?;
                    stats.copied_attachments += 1;
                }
                Record::Metadata(m) => {
                    w.write_metadata(&m).map_err(out_err)?;
                    stats.copied_metadata += 1;
                }
                // Everything after the data section repeats what was read (summary).
                Record::DataEnd(_) => return Ok(Flow::Stop),
                _ => {}
            }
            Ok(Flow::Continue)
        })?;

        // lapmcap's own schemas and channels, numbered after the input's.
        let mut own = OwnChannels {
            encoding,
            ids: BTreeMap::new(),
        };
        let mut next_schema = max_schema;
        let mut next_channel = max_channel;
        let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
        for (name, json_schema) in JSON_SCHEMAS {
            next_schema = next_schema.checked_add(1).ok_or_else(|| {
                Error::input(input, "schemas", "no schema id left for lapmcap's channels")
            })?;
            let id = match encoding {
                OutputEncoding::Protobuf => {
                    w.add_schema_with_id(next_schema, name, "protobuf", DESCRIPTOR_SET)
                }
                OutputEncoding::Json => {
                    w.add_schema_with_id(next_schema, name, "jsonschema", json_schema.as_bytes())
                }
            }
            .map_err(out_err)?;
            schema_ids.insert(name, id);
        }
        let msg_enc = match encoding {
            OutputEncoding::Protobuf => "protobuf",
            OutputEncoding::Json => "json",
        };
        let mut topics: Vec<(&'static str, &'static str)> =
            vec![("/lapmcap/measured", "lapmcap.LapNode")];
        if study.optimal.is_some() {
            topics.push(("/lapmcap/p1", "lapmcap.LapNode"));
            topics.push(("/lapmcap/p3", "lapmcap.LapNode"));
            topics.push(("/lapmcap/delta", "lapmcap.DeltaNode"));
        }
        topics.push(("/lapmcap/envelope", "lapmcap.Envelope"));
        topics.push(("/lapmcap/summary", "lapmcap.Summary"));
        let md = BTreeMap::new();
        for (topic, schema) in &topics {
            next_channel = next_channel.checked_add(1).ok_or_else(|| {
                Error::input(
                    input,
                    "channels",
                    "no channel id left for lapmcap's channels",
                )
            })?;
            let id = w
                .add_channel_with_id(next_channel, schema_ids[schema], topic, msg_enc, &md)
                .map_err(out_err)?;
            own.ids.insert(topic, id);
        }

        // Per-node messages are stamped with the measured lap's clock time at s.
        let t = &study.table;
        let stamp = |k: usize| t.t0_ns + (t.t_s[k].max(0.0) * 1e9).round() as u64;
        let mut put = |w: &mut mcap::Writer<_>,
                       topic: &str,
                       seq: u32,
                       time: u64,
                       data: &[u8]|
         -> Result<()> {
            let header = mcap::records::MessageHeader {
                channel_id: own.ids[topic],
                sequence: seq,
                log_time: time,
                publish_time: time,
            };
            w.write_to_known_channel(&header, data).map_err(out_err)?;
            stats.lapmcap_messages += 1;
            Ok(())
        };
        for (k, m) in measured_nodes(study, derived).iter().enumerate() {
            put(
                &mut w,
                "/lapmcap/measured",
                k as u32,
                stamp(k),
                &encode(own.encoding, m)?,
            )?;
        }
        if let (Some(opt), Some(d1), Some(d3)) = (&study.optimal, &derived.p1, &derived.p3) {
            for (topic, sol, d) in [("/lapmcap/p1", &opt.p1, d1), ("/lapmcap/p3", &opt.p3, d3)] {
                for (k, m) in optimal_nodes(study, sol, &d.t_opt).iter().enumerate() {
                    put(
                        &mut w,
                        topic,
                        k as u32,
                        stamp(k.min(t.n() - 1)),
                        &encode(own.encoding, m)?,
                    )?;
                }
            }
            for k in 0..t.n().min(d1.dv.len()).min(d3.dv.len()) {
                let m = pb::DeltaNode {
                    s_m: t.s_m[k],
                    dv_p1_mps: d1.dv[k],
                    dt_p1_s: d1.dt[k],
                    dv_p3_mps: d3.dv[k],
                    dt_p3_s: d3.dt[k],
                };
                put(
                    &mut w,
                    "/lapmcap/delta",
                    k as u32,
                    stamp(k),
                    &encode(own.encoding, &m)?,
                )?;
            }
        }
        put(
            &mut w,
            "/lapmcap/envelope",
            0,
            t.t0_ns,
            &encode(own.encoding, &envelope_msg(study))?,
        )?;
        let summary = summary_msg(study);
        put(
            &mut w,
            "/lapmcap/summary",
            0,
            t.t0_ns,
            &encode(own.encoding, &summary)?,
        )?;
        w.finish().map_err(out_err)?;
        drop(w);
        Ok(stats)
    })
}
