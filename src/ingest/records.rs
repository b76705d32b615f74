//! Bounded MCAP record walking: every reader of lapmcap (telemetry, `inspect`, the copy
//! into `<stem>.lapmcap.mcap`, the built-in logger map, map suggestions) goes through
//! here, so a hostile file costs memory and time bounded by a documented limit, never by
//! what its headers declare.
//!
//! The limit ([`max_record_size`], default [`DEFAULT_MAX_RECORD_SIZE`] = 256 MiB, raised
//! with `--max-record-size`) applies to
//! - every record that is decoded or decompressed: messages, schemas, channels and
//!   metadata, at the top level or inside a chunk, and every record inside a chunk;
//! - every chunk's declared decompressed size, checked from its header before anything is
//!   decompressed (a 131 KB chunk declaring 4 GiB is refused at once).
//!
//! Top-level records are read in place from the memory-mapped input (no copy). Records of
//! an uncompressed chunk are read in place too. A compressed chunk is decompressed as a
//! stream, one record at a time, by the `mcap` crate's sans-io reader with the same
//! limit: the decompression buffer holds at most one record, the decompressor never
//! writes past the chunk's declared size, and each record is handed on borrowed from that
//! buffer (one copy: the decompression itself). Top-level attachments are not limited:
//! they are mapped, never decoded, and copied to the output as they are.
//!
//! Errors: a limit exceeded is [`Error::Input`] naming the file, the record's byte offset
//! and `--max-record-size` (exit 2); a malformed file is [`Error::Mcap`].

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use crate::error::{Error, Result};
use std::path::Path;

/// The default limit on one record and on one chunk's decompressed size [bytes]: far
/// above any telemetry message, below what a hostile header could make a reader allocate.
pub const DEFAULT_MAX_RECORD_SIZE: u64 = 256 << 20;

static MAX_RECORD: AtomicU64 = AtomicU64::new(DEFAULT_MAX_RECORD_SIZE);

/// The limit in force (see the module docs) [bytes].
pub fn max_record_size() -> u64 {
    MAX_RECORD.load(Ordering::Relaxed)
}

/// Sets the limit for every read of this process (`--max-record-size`); at least 1 KiB.
pub fn set_max_record_size(bytes: u64) {
    MAX_RECORD.store(bytes.max(1024), Ordering::Relaxed);
}

/// A byte count for messages: "4.0 GiB", "256 MiB", "812 B".
pub fn human_bytes(n: u64) -> String {
    const UNITS: [(&str, u64); 3] = [("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)];
    for (u, k) in UNITS {
        if n >= k {
            let x = n as f64 / k as f64;
            return if x.fract() == 0.0 {
                format!("{x:.0} {u}")
            } else {
                format!("{x:.1} {u}")
            };
        }
    }
    format!("{n} B")
}

/// One record handed to a visitor.
pub struct Rec<'a> {
    pub record: Record<'a>,
    /// True for a record read out of a chunk.
    pub in_chunk: bool,
    /// Byte offset of the top-level record (the chunk, for a record inside one).
    pub offset: u64,
}

/// Whether a visitor wants more records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// The error of a malformed file.
pub fn mcap_err(path: &Path, e: McapError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        source: e,
    }
}

fn too_large(path: &Path, offset: u64, what: &str, len: u64, limit: u64) -> Error {
    Error::input(
        path,
        format!("record at byte {offset}"),
        format!(
            "{what} {} ({len} bytes) is above the {} limit on one record; \
             pass --max-record-size to raise it if the file is genuine",
            human_bytes(len),
            human_bytes(limit)
        ),
    )
}

fn op_name(opcode: u8) -> &'static str {
    match opcode {
        op::MESSAGE => "a message of",
        op::SCHEMA => "a schema of",
        op::CHANNEL => "a channel record of",
        op::METADATA => "a metadata record of",
        op::CHUNK => "a chunk of",
        _ => "a record of",
    }
}

/// Records whose size the limit bounds at the top level (they are decoded).
fn limited_top_level(opcode: u8) -> bool {
    matches!(
        opcode,
        op::MESSAGE | op::SCHEMA | op::CHANNEL | op::METADATA
    )
}

/// An attachment body too short for its own header makes `mcap::parse_record` slice out
/// of range; refuse it here as the truncated record it is.
fn attachment_fits(body: &[u8]) -> bool {
    let u32_at = |p: usize| -> Option<usize> {
        body.get(p..p + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    // log_time, create_time, name (u32 len + bytes), media_type (u32 len + bytes),
    // data_len (u64), data, crc (u32).
    let Some(name) = u32_at(16) else { return false };
    let Some(p) = 20usize.checked_add(name) else {
        return false;
    };
    let Some(media) = u32_at(p) else { return false };
    let header = p.saturating_add(4).saturating_add(media).saturating_add(8);
    header.saturating_add(4) <= body.len()
}

/// Parses one record's body, refusing what the `mcap` crate cannot parse safely.
fn parse<'a>(path: &Path, opcode: u8, body: &'a [u8]) -> Result<Record<'a>> {
    if opcode == op::ATTACHMENT && !attachment_fits(body) {
        return Err(mcap_err(path, McapError::UnexpectedEoc));
    }
    mcap::parse_record(opcode, body).map_err(|e| mcap_err(path, e))
}

/// The top-level records of `data` (an MCAP file's bytes, magic included), in place.
struct TopLevel<'a> {
    data: &'a [u8],
    pos: usize,
}

/// One top-level record: opcode, body, offset of its opcode.
type Raw<'a> = (u8, &'a [u8], u64);

impl<'a> TopLevel<'a> {
    fn new(path: &Path, data: &'a [u8]) -> Result<TopLevel<'a>> {
        if !data.starts_with(mcap::MAGIC) {
            return Err(mcap_err(path, McapError::BadMagic));
        }
        Ok(TopLevel {
            data,
            pos: mcap::MAGIC.len(),
        })
    }

    /// The next record; `None` at the end magic.
    fn next(&mut self, path: &Path) -> Result<Option<Raw<'a>>> {
        let rest = &self.data[self.pos..];
        if rest == mcap::MAGIC {
            return Ok(None);
        }
        let (op, len, body) =
            split_record(rest).ok_or_else(|| mcap_err(path, McapError::UnexpectedEof))?;
        let offset = self.pos as u64;
        self.pos += 9 + len;
        Ok(Some((op, body, offset)))
    }
}

/// Opcode, length and body of the record at the start of `buf`, when it fits.
fn split_record(buf: &[u8]) -> Option<(u8, usize, &[u8])> {
    let head = buf.get(..9)?;
    let len = u64::from_le_bytes(head[1..9].try_into().ok()?);
    let len = usize::try_from(len).ok()?;
    let body = buf.get(9..9usize.checked_add(len)?)?;
    Some((head[0], len, body))
}

/// Visits every record of the data section of `data` in file order, opening chunks
/// (their records come with `in_chunk`), up to and including the data end record; then
/// checks that the summary section runs to the end magic. `path` names the file in
/// errors.
pub fn walk(
    path: &Path,
    data: &[u8],
    mut visit: impl FnMut(Rec<'_>) -> Result<Flow>,
) -> Result<()> {
    let limit = max_record_size();
    let mut top = TopLevel::new(path, data)?;
    let mut in_data = true;
    while let Some((opcode, body, offset)) = top.next(path)? {
        // The summary section repeats what the data section said: its records are
        // walked (so a truncated file is reported) but not visited.
        if !in_data {
            continue;
        }
        if limited_top_level(opcode) && body.len() as u64 > limit {
            return Err(too_large(
                path,
                offset,
                op_name(opcode),
                body.len() as u64,
                limit,
            ));
        }
        if opcode == op::CHUNK {
            if walk_chunk(path, &data[offset as usize..], offset, &mut visit)? == Flow::Stop {
                return Ok(());
            }
            continue;
        }
        if opcode == op::DATA_END || opcode == op::FOOTER {
            in_data = false;
        }
        let record = parse(path, opcode, body)?;
        let flow = visit(Rec {
            record,
            in_chunk: false,
            offset,
        })?;
        if flow == Flow::Stop {
            return Ok(());
        }
    }
    Ok(())
}

/// Visits the records inside the chunk record at the start of `chunk` (opcode, length,
/// body; `offset` is its position in the file). Checks the declared decompressed size
/// against the limit before decompressing anything.
pub fn walk_chunk(
    path: &Path,
    chunk: &[u8],
    offset: u64,
    visit: &mut dyn FnMut(Rec<'_>) -> Result<Flow>,
) -> Result<Flow> {
    let limit = max_record_size();
    let (opcode, len, body) =
        split_record(chunk).ok_or_else(|| mcap_err(path, McapError::UnexpectedEof))?;
    if opcode != op::CHUNK {
        return Err(mcap_err(path, McapError::BadIndex));
    }
    let (header, records) = match parse(path, op::CHUNK, body)? {
        Record::Chunk { header, data } => (header, data),
        _ => return Err(mcap_err(path, McapError::BadIndex)),
    };
    if header.uncompressed_size > limit {
        return Err(too_large(
            path,
            offset,
            "a chunk that decompresses to",
            header.uncompressed_size,
            limit,
        ));
    }
    if header.compression.is_empty() {
        // In place, like the top level.
        let mut rest: &[u8] = &records;
        while !rest.is_empty() {
            let (op, rlen, rbody) =
                split_record(rest).ok_or_else(|| mcap_err(path, McapError::UnexpectedEoc))?;
            if rlen as u64 > limit {
                return Err(too_large(path, offset, op_name(op), rlen as u64, limit));
            }
            rest = &rest[9 + rlen..];
            let record = parse(path, op, rbody)?;
            if visit(Rec {
                record,
                in_chunk: true,
                offset,
            })? == Flow::Stop
            {
                return Ok(Flow::Stop);
            }
        }
        return Ok(Flow::Continue);
    }
    if !matches!(header.compression.as_str(), "zstd" | "lz4") {
        return Err(mcap_err(
            path,
            McapError::UnsupportedCompression(header.compression.clone()),
        ));
    }
    // A stream decompression of this one chunk record, bounded by the limit per record and
    // by the declared size (checked above) in total. No record inside can be longer than
    // the chunk declares, so a record length past that is refused before the reader
    // reserves its buffer (it zero-fills a record's length up front); 64 KiB at least, so
    // the compressed input can always be buffered a block at a time.
    let per_record = limit.min(header.uncompressed_size.max(64 << 10));
    let mut src: &[u8] = &chunk[..9 + len];
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(usize::try_from(per_record).unwrap_or(usize::MAX)),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| match e {
            McapError::RecordTooLarge { opcode, len } if len > limit => {
                too_large(path, offset, op_name(opcode), len, limit)
            }
            McapError::RecordTooLarge { opcode, len } => Error::input(
                path,
                format!("record at byte {offset}"),
                format!(
                    "{} {} ({len} bytes) inside a chunk that declares only {} ({} bytes)",
                    op_name(opcode),
                    human_bytes(len),
                    human_bytes(header.uncompressed_size),
                    header.uncompressed_size
                ),
            ),
            McapError::ChunkTooLarge(n) => too_large(path, offset, "a chunk of", n, limit),
            McapError::DecompressionError(m) if m.contains("uncompressed bytes remaining") => {
                Error::input(
                    path,
                    format!("record at byte {offset}"),
                    format!(
                        "the chunk inflates past its declared size of {} ({} bytes); \
                         decompression was stopped there",
                        human_bytes(header.uncompressed_size),
                        header.uncompressed_size
                    ),
                )
            }
            e => mcap_err(path, e),
        })? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(src.len());
                reader.insert(n).copy_from_slice(&src[..n]);
                reader.notify_read(n);
                src = &src[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                let record = parse(path, opcode, data)?;
                if visit(Rec {
                    record,
                    in_chunk: true,
                    offset,
                })? == Flow::Stop
                {
                    return Ok(Flow::Stop);
                }
            }
        }
    }
    Ok(Flow::Continue)
}

/// One message with its channel.
pub struct Message<'a> {
    pub channel: &'a mcap::Channel<'static>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// Visits every message of the file in file order, each with its channel (schemas and
/// channels are collected as they come, with the `mcap` crate's consistency checks).
pub fn messages(
    path: &Path,
    data: &[u8],
    mut visit: impl FnMut(Message<'_>) -> Result<Flow>,
) -> Result<()> {
    let mut channels = mcap::read::ChannelAccumulator::default();
    walk(path, data, |rec| {
        match rec.record {
            Record::Schema { header, data } => channels
                .add_schema_from_slice(header, &data)
                .map_err(|e| mcap_err(path, e))?,
            Record::Channel(c) => channels.add_channel(c).map_err(|e| mcap_err(path, e))?,
            Record::Message { header, data } => {
                let channel: Arc<mcap::Channel<'static>> =
                    channels.get(header.channel_id).ok_or_else(|| {
                        mcap_err(
                            path,
                            McapError::UnknownChannel(header.sequence, header.channel_id),
                        )
                    })?;
                return visit(Message {
                    channel: &channel,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: &data,
                });
            }
            _ => {}
        }
        Ok(Flow::Continue)
    })
}

/// Visits the messages of one indexed chunk (`ci` from the file's summary), each with its
/// channel from the summary.
pub fn chunk_messages(
    path: &Path,
    data: &[u8],
    summary: &mcap::Summary,
    ci: &mcap::records::ChunkIndex,
    visit: &mut dyn FnMut(Message<'_>) -> Result<Flow>,
) -> Result<Flow> {
    let bad_index = || mcap_err(path, McapError::BadIndex);
    let start = usize::try_from(ci.chunk_start_offset).map_err(|_| bad_index())?;
    let len = usize::try_from(ci.chunk_length).map_err(|_| bad_index())?;
    let end = start.checked_add(len).ok_or_else(bad_index)?;
    let chunk = data.get(start..end).ok_or_else(bad_index)?;
    walk_chunk(path, chunk, ci.chunk_start_offset, &mut |rec| {
        if let Record::Message { header, data } = rec.record {
            let channel = summary.channels.get(&header.channel_id).ok_or_else(|| {
                mcap_err(
                    path,
                    McapError::UnknownChannel(header.sequence, header.channel_id),
                )
            })?;
            return visit(Message {
                channel,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: &data,
            });
        }
        Ok(Flow::Continue)
    })
}
