//! Memory-mapped MCAP reading. Uses the summary's chunk indexes, when the file has them,
//! to decompress only the chunks that hold wanted channels, and falls back to a linear
//! read of the whole file otherwise; both through the bounded record walk of
//! [`super::records`]. Also the channel scan behind `lapmcap inspect`.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use memmap2::Mmap;
use serde::Serialize;

use super::records::{self, Flow};
use crate::error::{Error, Result};

/// A read-only memory map of an input file. The input is never modified.
pub fn map_file(path: &Path) -> Result<Mmap> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // SAFETY: the map is read-only and private to this process; lapmcap never writes
    // to its inputs. A concurrent writer truncating the file is outside its contract.
    unsafe { Mmap::map(&file) }.map_err(|e| Error::io(path, e))
}

/// How a read went.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReadStats {
    /// True when chunk indexes from the summary were used.
    pub indexed: bool,
    pub chunks_read: usize,
    pub chunks_skipped: usize,
    pub messages_seen: u64,
}

/// One message handed to a visitor, with its channel (topic, encoding, schema).
pub use super::records::Message as Msg;

/// Visits every message on the given topics. `progress(done, total)` is called as the
/// read advances (bytes or chunks). Memory and time are bounded by
/// [`records::max_record_size`] (see [`records`]).
pub fn read_topics(
    path: &Path,
    data: &[u8],
    topics: &[&str],
    progress: &dyn Fn(u64, u64),
    mut visit: impl FnMut(Msg<'_>) -> Result<()>,
) -> Result<ReadStats> {
    let wanted: HashSet<&str> = topics.iter().copied().collect();
    let mut stats = ReadStats::default();
    // A summary that cannot be parsed is not fatal: the linear read decides.
    if let Ok(Some(summary)) = mcap::Summary::read(data) {
        // The indexed read needs every chunk indexed, its channels in the summary, and
        // message indexes that say which channels each chunk holds; otherwise (channels
        // only inside chunks, no message indexes) a linear read costs the same and is safe.
        let complete_index = !summary.chunk_indexes.is_empty()
            && summary
                .stats
                .as_ref()
                .map(|s| s.chunk_count as usize == summary.chunk_indexes.len())
                .unwrap_or(true)
            && summary.chunk_indexes.iter().all(|ci| {
                !ci.message_index_offsets.is_empty()
                    && ci
                        .message_index_offsets
                        .keys()
                        .all(|id| summary.channels.contains_key(id))
            });
        if complete_index {
            stats.indexed = true;
            let ids: HashSet<u16> = summary
                .channels
                .values()
                .filter(|c| wanted.contains(c.topic.as_str()))
                .map(|c| c.id)
                .collect();
            let total = summary.chunk_indexes.len() as u64;
            for (i, ci) in summary.chunk_indexes.iter().enumerate() {
                if !ci.message_index_offsets.keys().any(|id| ids.contains(id)) {
                    stats.chunks_skipped += 1;
                    continue;
                }
                stats.chunks_read += 1;
                records::chunk_messages(path, data, &summary, ci, &mut |m| {
                    stats.messages_seen += 1;
                    if ids.contains(&m.channel.id) {
                        visit(m)?;
                    }
                    Ok(Flow::Continue)
                })?;
                progress(i as u64 + 1, total);
            }
            return Ok(stats);
        }
    }
    let total = data.len() as u64;
    let mut i = 0u64;
    records::messages(path, data, |m| {
        stats.messages_seen += 1;
        if wanted.contains(m.channel.topic.as_str()) {
            visit(m)?;
        }
        if i % 4096 == 0 {
            progress(i.min(total), total);
        }
        i += 1;
        Ok(Flow::Continue)
    })?;
    Ok(stats)
}

/// What `inspect` reports of one channel.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub message_count: u64,
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    /// Messages per second over the channel's own time span.
    pub rate_hz: Option<f64>,
}

/// Every channel in the file with its message count and rate (one full pass).
pub fn scan_channels(path: &Path, data: &[u8]) -> Result<Vec<ChannelInfo>> {
    let mut chans: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let add_channel = |chans: &mut BTreeMap<u16, ChannelInfo>, c: &mcap::Channel<'_>| {
        chans.entry(c.id).or_insert_with(|| ChannelInfo {
            id: c.id,
            topic: c.topic.clone(),
            message_encoding: c.message_encoding.clone(),
            schema_name: c.schema.as_ref().map(|s| s.name.clone()),
            schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()),
            message_count: 0,
            first_log_time_ns: None,
            last_log_time_ns: None,
            rate_hz: None,
        });
    };
    if let Ok(Some(summary)) = mcap::Summary::read(data) {
        for c in summary.channels.values() {
            add_channel(&mut chans, c);
        }
    }
    records::messages(path, data, |m| {
        add_channel(&mut chans, m.channel);
        if let Some(ci) = chans.get_mut(&m.channel.id) {
            ci.message_count += 1;
            ci.first_log_time_ns = Some(
                ci.first_log_time_ns
                    .map_or(m.log_time, |t| t.min(m.log_time)),
            );
            ci.last_log_time_ns = Some(
                ci.last_log_time_ns
                    .map_or(m.log_time, |t| t.max(m.log_time)),
            );
        }
        Ok(Flow::Continue)
    })?;
    for ci in chans.values_mut() {
        if let (Some(a), Some(b)) = (ci.first_log_time_ns, ci.last_log_time_ns) {
            if b > a && ci.message_count > 1 {
                ci.rate_hz = Some((ci.message_count - 1) as f64 / ((b - a) as f64 * 1e-9));
            }
        }
    }
    Ok(chans.into_values().collect())
}
