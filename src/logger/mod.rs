//! Motorsport logger files into MCAP: MoTeC `.ld` (through the `motec-i2` crate), the
//! CSV exports of AiM Race Studio, MoTeC i2, RaceCapture and RaceChrono, Racelogic
//! VBOX `.vbo` text files, and the CSV exports of the GPS lap-timer apps TrackAddict,
//! Harry's LapTimer and RaceBox. Every channel is kept at its
//! own rate, grouped by rate into JSON topics (`/motec/20hz`) whose JSON Schema keeps each
//! channel's name and unit; the header becomes MCAP metadata; the logger's own lap timing
//! becomes `/logger/laps`; GPS positions are projected to `/logger/xy`. The conversion
//! streams: samples go through the `mcap` crate's chunked writer as they are read.
//! Protobuf (proto2 descriptors built at run time) is an option beside JSON.
//! [`builtin_map`] then reads such a file with no user map.
//!
//! Layout: `ld.rs` (MoTeC `.ld`), `csvlog.rs` (AiM and MoTeC CSV), `racecapture.rs`,
//! `racechrono.rs` (RaceChrono CSV, format 3), `vbox.rs` (VBOX `.vbo`),
//! `trackaddict.rs`, `harrys.rs`, `racebox.rs` (the lap-timer apps, over the row stream
//! of `appcsv.rs`),
//! `timing.rs` (line crossings), `write.rs` (the MCAP writer), `proto.rs` (its protobuf
//! encoding), `map.rs` (built-in maps),
//! `header.rs` (dates, channel keys, header metadata helpers).

mod appcsv;
pub mod axes;
mod csvlog;
mod harrys;
mod header;
mod ld;
pub mod map;
mod proto;
mod racebox;
mod racecapture;
mod racechrono;
pub mod timing;
mod trackaddict;
mod vbox;
mod write;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
pub use crate::schema::OutputEncoding;
pub use map::{builtin_map, BuiltinMap, FedBy};
pub use timing::{Crossing, LapSource};

/// The logger file formats lapmcap converts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogFormat {
    /// MoTeC i2 binary log (`.ld`).
    MotecLd,
    /// MoTeC i2 "Export Data" CSV.
    MotecCsv,
    /// AiM Race Studio CSV export.
    AimCsv,
    /// RaceCapture (Autosport Labs) CSV log.
    RaceCapture,
    /// RaceChrono Pro CSV export (format 3).
    RaceChrono,
    /// Racelogic VBOX `.vbo` text file.
    Vbox,
    /// TrackAddict (HP Tuners) CSV export, the RaceRender data format.
    TrackAddict,
    /// Harry's GPS LapTimer CSV export.
    HarrysLapTimer,
    /// RaceBox (Mini / Micro) CSV session export.
    RaceBox,
}

impl LogFormat {
    /// A human name.
    pub fn name(self) -> &'static str {
        match self {
            LogFormat::MotecLd => "MoTeC .ld",
            LogFormat::MotecCsv => "MoTeC i2 CSV export",
            LogFormat::AimCsv => "AiM CSV export",
            LogFormat::RaceCapture => "RaceCapture CSV log",
            LogFormat::RaceChrono => "RaceChrono CSV export",
            LogFormat::Vbox => "VBOX .vbo",
            LogFormat::TrackAddict => "TrackAddict CSV export",
            LogFormat::HarrysLapTimer => "Harry's LapTimer CSV export",
            LogFormat::RaceBox => "RaceBox CSV export",
        }
    }

    /// The first segment of this logger's topics (`/motec/20hz`).
    pub fn topic_prefix(self) -> &'static str {
        match self {
            LogFormat::MotecLd | LogFormat::MotecCsv => "motec",
            LogFormat::AimCsv => "aim",
            LogFormat::RaceCapture => "racecapture",
            LogFormat::RaceChrono => "racechrono",
            LogFormat::Vbox => "vbox",
            LogFormat::TrackAddict => "trackaddict",
            LogFormat::HarrysLapTimer => "harrys",
            LogFormat::RaceBox => "racebox",
        }
    }

    /// The tag written in the `logger.header` metadata record (`format` key).
    pub fn tag(self) -> &'static str {
        match self {
            LogFormat::MotecLd => "motec-ld",
            LogFormat::MotecCsv => "motec-csv",
            LogFormat::AimCsv => "aim-csv",
            LogFormat::RaceCapture => "racecapture-csv",
            LogFormat::RaceChrono => "racechrono-csv",
            LogFormat::Vbox => "vbox-vbo",
            LogFormat::TrackAddict => "trackaddict-csv",
            LogFormat::HarrysLapTimer => "harrys-laptimer-csv",
            LogFormat::RaceBox => "racebox-csv",
        }
    }

    /// The format of a `format` tag.
    pub fn from_tag(tag: &str) -> Option<LogFormat> {
        [
            LogFormat::MotecLd,
            LogFormat::MotecCsv,
            LogFormat::AimCsv,
            LogFormat::RaceCapture,
            LogFormat::RaceChrono,
            LogFormat::Vbox,
            LogFormat::TrackAddict,
            LogFormat::HarrysLapTimer,
            LogFormat::RaceBox,
        ]
        .into_iter()
        .find(|f| f.tag() == tag)
    }
}

/// A point on the earth (degrees), e.g. a start–finish line for GPS lap timing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// How to convert.
#[derive(Debug, Clone)]
pub struct ConvertOptions {
    /// The message encoding: JSON (with JSON Schemas, the default) or protobuf (each
    /// topic's type as a proto2 FileDescriptorSet in its schema record).
    pub encoding: OutputEncoding,
    /// Uncompressed bytes buffered per MCAP chunk (the memory bound of the conversion).
    pub chunk_size: u64,
    /// zstd level of the chunks.
    pub zstd_level: u32,
    /// The start–finish line for GPS lap timing, used when the file has no logger timing
    /// (beacon markers, Running Lap Time). Without it there is no GPS timing.
    pub finish_line: Option<GeoPoint>,
}

impl Default for ConvertOptions {
    fn default() -> Self {
        ConvertOptions {
            encoding: OutputEncoding::Json,
            chunk_size: 4 << 20,
            zstd_level: 3,
            finish_line: None,
        }
    }
}

/// One converted channel.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelReport {
    /// The name in the logger file.
    pub name: String,
    pub unit: String,
    pub rate_hz: f64,
    pub topic: String,
    /// The JSON field (a valid dotted map path: no dots).
    pub field: String,
    /// Samples written.
    pub samples: u64,
}

/// What a conversion did.
#[derive(Debug, Clone, Serialize)]
pub struct ConvertReport {
    pub format: LogFormat,
    pub channels: Vec<ChannelReport>,
    /// Each rate group's topic with its rate [Hz].
    pub topics: Vec<(String, f64)>,
    pub messages: u64,
    /// Names of the MCAP metadata records written.
    pub metadata: Vec<String>,
    /// Line crossings written to `/logger/laps` (the log-start message excluded).
    pub crossings: Vec<Crossing>,
    /// Whether `/logger/xy` was written (GPS present).
    pub xy: bool,
    /// Things the user should know (assumptions, dropped samples, disagreements).
    pub notes: Vec<String>,
}

/// The topic of the line crossings.
pub const LAPS_TOPIC: &str = "/logger/laps";
/// The topic of the GPS positions projected to local x/y.
pub const XY_TOPIC: &str = "/logger/xy";
/// Schema names of the derived topics; rate groups are `lapmcap.logger.<prefix>.<rate>`.
pub const LAPS_SCHEMA: &str = "lapmcap.logger.LapCrossing";
pub const XY_SCHEMA: &str = "lapmcap.logger.LocalXY";
/// The metadata record that holds the file header (and the `format` tag).
pub const HEADER_RECORD: &str = "logger.header";
/// The key of [`HEADER_RECORD`] that gives the GPS's own update rate [Hz], when the
/// logger states it (RaceChrono's `device_update_rate` of its GPS source).
pub const GPS_UPDATE_KEY: &str = "gps_update_rate_hz";
/// The key of [`HEADER_RECORD`] set (`true`) when the logger's accelerations are its own
/// calculation from the GPS (Harry's LapTimer's `ACCELERATIONSOURCE` CALCULATED).
pub const ACCEL_FROM_GPS_KEY: &str = "accelerations_from_gps";

/// The GPS update rate [Hz] the `logger.header` record of a converted file states
/// ([`GPS_UPDATE_KEY`]), whatever map reads the file; `None` without one.
pub fn stated_gps_rate(data: &[u8]) -> Option<f64> {
    let summary = mcap::Summary::read(data).ok()??;
    summary
        .metadata_indexes
        .iter()
        .filter(|m| m.name == HEADER_RECORD)
        .find_map(|mi| gps_rate_of(&mcap::read::metadata(data, mi).ok()?.metadata))
}

/// The GPS update rate [Hz] a header record's entries state ([`GPS_UPDATE_KEY`]): a
/// finite rate above zero, else `None`.
pub(crate) fn gps_rate_of(header: &std::collections::BTreeMap<String, String>) -> Option<f64> {
    header
        .get(GPS_UPDATE_KEY)?
        .parse::<f64>()
        .ok()
        .filter(|r| r.is_finite() && *r > 0.0)
}

/// A channel as a reader found it.
#[derive(Debug, Clone)]
pub(crate) struct Channel {
    pub name: String,
    pub unit: String,
    pub rate_hz: f64,
    /// Extra words for the schema's description (short name, declared range…).
    pub note: String,
}

/// What a reader knows before the first sample.
#[derive(Debug, Clone)]
pub(crate) struct LogHeader {
    pub format: LogFormat,
    pub channels: Vec<Channel>,
    /// Channel indices per rate group; every channel is in exactly one group.
    pub groups: Vec<Vec<usize>>,
    /// The rate of each group [Hz].
    pub group_rates: Vec<f64>,
    /// Log time of t = 0 [ns since the Unix epoch], 0 when the header has no date.
    pub start_ns: u64,
    /// MCAP metadata records (name → key/value).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// The logger's beacon markers [s since the log start] and segment times [s] from
    /// the header, when it has them.
    pub beacon_markers: Vec<f64>,
    pub segment_times: Vec<f64>,
    /// The logger's own lap-number channel (RaceChrono `lap_number`): a crossing where
    /// its value changes, at the first sample of the new lap.
    pub lap_channel: Option<String>,
    /// The logger's own time of each lap by its number on `lap_channel` (TrackAddict's
    /// `# Lap N:` lines, RaceBox's `Lap N,` header rows): (lap number, time [s]); each is
    /// kept as the logged time of the crossing that ends that lap.
    pub lap_times: Vec<(i64, f64)>,
    /// A start–finish line the file gives (VBOX `[laptiming]`), as two points across
    /// the track; used only when the GPS path crosses it.
    pub start_line: Option<(GeoPoint, GeoPoint)>,
    pub notes: Vec<String>,
}

/// A stream of samples, one rate group at a time, in time order within each group.
pub(crate) trait Samples {
    /// The next sample: (group, time since the log start [s]); `out` receives one value
    /// per channel of the group (`None` where this sample does not carry it).
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>>;
}

/// The format of a file from its content (and extension), or `None` when it is none of
/// the logger formats (an MCAP file, say).
pub fn detect(path: &Path) -> Option<LogFormat> {
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path)
        .ok()?
        .take(4096)
        .read_to_end(&mut head)
        .ok()?;
    detect_bytes(&head, path)
}

fn detect_bytes(head: &[u8], path: &Path) -> Option<LogFormat> {
    if head.starts_with(b"\x89MCAP") {
        return None;
    }
    if ld::looks_like_ld(head) {
        return Some(LogFormat::MotecLd);
    }
    let ext_ld = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ld"));
    if ext_ld {
        return Some(LogFormat::MotecLd);
    }
    if racechrono::sniff(head) {
        return Some(LogFormat::RaceChrono);
    }
    let ext_vbo = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vbo"));
    if ext_vbo || vbox::sniff(head) {
        return Some(LogFormat::Vbox);
    }
    if trackaddict::sniff(head) {
        return Some(LogFormat::TrackAddict);
    }
    if harrys::sniff(head) {
        return Some(LogFormat::HarrysLapTimer);
    }
    if racebox::sniff(head) {
        return Some(LogFormat::RaceBox);
    }
    csvlog::sniff(head)
}

/// The formats lapmcap reads, for the refusal of a file it does not know.
pub(crate) const KNOWN: &str =
    "MoTeC .ld; AiM, MoTeC, RaceCapture, RaceChrono, TrackAddict, Harry's LapTimer, RaceBox CSV; VBOX .vbo";

/// The first line of a file as it can be quoted in one line of an error: printable
/// characters only, at most 60 of them.
pub(crate) fn first_line(head: &[u8]) -> String {
    let text = String::from_utf8_lossy(head);
    let line = text
        .trim_start_matches('\u{feff}')
        .split(['\n', '\r'])
        .next()
        .unwrap_or("");
    let mut out: String = line
        .chars()
        .map(|c| if c.is_control() { '.' } else { c })
        .take(60)
        .collect();
    if line.chars().count() > 60 {
        out.push('…');
    }
    out
}

/// The error for a file that is neither MCAP nor a logger export lapmcap knows.
pub(crate) fn unrecognised(path: &Path) -> Error {
    let mut head = Vec::with_capacity(512);
    if let Ok(f) = std::fs::File::open(path) {
        let _ = f.take(512).read_to_end(&mut head);
    }
    Error::Unrecognised {
        path: path.to_path_buf(),
        known: KNOWN.to_string(),
        first_line: first_line(&head),
    }
}

/// `Err` when `path` is neither an MCAP file (by its magic) nor a logger file: the one
/// line that says what it is not. An unreadable file is an I/O error.
pub fn check_known(path: &Path) -> Result<()> {
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path)
        .and_then(|f| f.take(4096).read_to_end(&mut head))
        .map_err(|e| Error::io(path, e))?;
    if head.starts_with(b"\x89MCAP") || detect_bytes(&head, path).is_some() {
        return Ok(());
    }
    Err(unrecognised(path))
}

/// Opens a logger file: its header and its sample stream.
fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let format = detect(path).map_or_else(
        || {
            // Let the CSV sniffer say what was expected.
            std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
            Err(unrecognised(path))
        },
        Ok,
    )?;
    match format {
        LogFormat::MotecLd => ld::open(path),
        LogFormat::MotecCsv | LogFormat::AimCsv => csvlog::open(path, format),
        LogFormat::RaceCapture => racecapture::open(path),
        LogFormat::RaceChrono => racechrono::open(path),
        LogFormat::Vbox => vbox::open(path),
        LogFormat::TrackAddict => trackaddict::open(path),
        LogFormat::HarrysLapTimer => harrys::open(path),
        LogFormat::RaceBox => racebox::open(path),
    }
}

/// Converts a logger file into an MCAP file at `output`, atomically (a temporary file
/// renamed into place when complete; the input is only read).
pub fn convert_file(input: &Path, output: &Path, opts: &ConvertOptions) -> Result<ConvertReport> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same(input, output) {
        return Err(Error::Usage(format!(
            "{}: the output would overwrite the input",
            output.display()
        )));
    }
    let (header, mut samples) = open(input)?;
    crate::atomic::write_atomic(output, |file| {
        let w = std::io::BufWriter::with_capacity(1 << 16, file);
        let (report, _) = write::convert(input, output, header, samples.as_mut(), opts, w)?;
        Ok(report)
    })
}

/// Converts a logger file into MCAP bytes in memory (for `ingest` and `inspect` of a
/// logger file given directly).
pub fn convert_to_bytes(input: &Path, opts: &ConvertOptions) -> Result<Vec<u8>> {
    convert_to_bytes_with_report(input, opts).map(|(b, _)| b)
}

/// [`convert_to_bytes`] with the conversion's report.
pub fn convert_to_bytes_with_report(
    input: &Path,
    opts: &ConvertOptions,
) -> Result<(Vec<u8>, ConvertReport)> {
    let (header, mut samples) = open(input)?;
    let cursor = std::io::Cursor::new(Vec::new());
    let (report, cursor) = write::convert(input, input, header, samples.as_mut(), opts, cursor)?;
    Ok((cursor.into_inner(), report))
}
