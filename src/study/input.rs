//! The input of a study: the bytes of one file — an MCAP file mapped read-only, or a
//! logger file (MoTeC `.ld`, AiM / MoTeC / RaceCapture CSV) converted to MCAP in memory —
//! and the channel map that reads it: the user's, else the built-in map of a logger
//! file (or of an MCAP written by `lapmcap convert`), else the canonical layout. The
//! analysis and the faithful copy into `<stem>.lapmcap.mcap` read the very same bytes.
//! The input is never modified.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::Result;
use crate::ingest::{reader, ChannelMap};
use crate::logger::{self, BuiltinMap, ConvertOptions, LogFormat};

/// The bytes of an input.
enum Bytes {
    Mapped(memmap2::Mmap),
    Converted(Vec<u8>),
}

/// Which channel map reads an input, and why.
#[derive(Debug, Clone)]
pub struct MapChoice {
    pub map: ChannelMap,
    /// "canonical", the map file, or "built-in <logger> map".
    pub name: String,
    /// The built-in map's report (which channel fed each signal), for a logger file.
    pub builtin: Option<BuiltinMap>,
}

/// What a logger input was converted from.
#[derive(Debug, Clone, Serialize)]
pub struct Converted {
    pub format: LogFormat,
    /// Every channel of the log: its name, unit and rate, and where it went.
    pub channels: Vec<logger::ChannelReport>,
    /// The logger's own line crossings and where they came from.
    pub crossings: Vec<logger::Crossing>,
    /// Notes of the conversion (assumptions, dropped samples).
    pub notes: Vec<String>,
}

/// One input file and its bytes.
pub struct Input {
    pub path: PathBuf,
    bytes: Bytes,
    /// Set when the file was a logger file converted in memory.
    pub converted: Option<Converted>,
}

impl Input {
    /// Opens `path`: maps an MCAP file read-only, converts a logger file in memory.
    pub fn open(path: &Path) -> Result<Input> {
        if let Some(format) = logger::detect(path) {
            let (data, report) =
                logger::convert_to_bytes_with_report(path, &ConvertOptions::default())?;
            return Ok(Input {
                path: path.to_path_buf(),
                bytes: Bytes::Converted(data),
                converted: Some(Converted {
                    format,
                    channels: report.channels,
                    crossings: report.crossings,
                    notes: report.notes,
                }),
            });
        }
        // Neither a logger file nor MCAP by its magic: one line that says what it is not
        // (not the MCAP reader's "bad magic").
        logger::check_known(path)?;
        Ok(Input {
            path: path.to_path_buf(),
            bytes: Bytes::Mapped(reader::map_file(path)?),
            converted: None,
        })
    }

    /// The file's bytes (MCAP).
    pub fn bytes(&self) -> &[u8] {
        match &self.bytes {
            Bytes::Mapped(m) => m,
            Bytes::Converted(v) => v,
        }
    }

    /// The file name without its extension (the stem of every output).
    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// The map that reads this input: `given` (a map and its name), else the built-in map
    /// of a logger file, else the canonical layout.
    pub fn map(&self, given: Option<&(ChannelMap, String)>) -> Result<MapChoice> {
        let builtin = match given {
            Some(_) => None,
            None => logger::builtin_map(&self.path, self.bytes())?,
        };
        self.map_with(given, builtin)
    }

    /// [`Self::map`] with the built-in map already made (`None` when there is none, or a
    /// map is given): the built-in map reads the file's channels, so a caller that also
    /// reports it makes it once.
    pub fn map_with(
        &self,
        given: Option<&(ChannelMap, String)>,
        builtin: Option<BuiltinMap>,
    ) -> Result<MapChoice> {
        if let Some((map, name)) = given {
            return Ok(MapChoice {
                map: map.clone(),
                name: name.clone(),
                builtin: None,
            });
        }
        if let Some(b) = builtin {
            let map = b.require(&self.path)?.clone();
            let name = format!(
                "built-in {} map",
                b.format.map_or("logger", LogFormat::name)
            );
            return Ok(MapChoice {
                map,
                name,
                builtin: Some(b),
            });
        }
        Ok(MapChoice {
            map: ChannelMap::canonical(),
            name: "canonical".to_string(),
            builtin: None,
        })
    }
}
