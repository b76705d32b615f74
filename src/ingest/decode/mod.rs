//! Message decoders chosen per channel from its MCAP schema, without code generation:
//! ROS 2 `cdr` messages with `ros2msg` schemas ([`cdr`], [`ros2msg`]), `protobuf` messages
//! with a FileDescriptorSet schema ([`protobuf`]) and `json` messages ([`json`]).
//!
//! Built for speed in two steps. A [`Decoder`] is made once per channel from its message
//! encoding and schema. [`Decoder::compile`] then resolves the channel map's dotted field
//! paths against the schema once (a path the schema does not have is an error naming
//! it and the close fields) and returns an [`Extractor`], which pulls every wanted field
//! of one message out in a single pass over its bytes: numbers as `f64` (integers
//! widened, booleans 0/1), and optionally the message's own time stamp
//! (`header.stamp` → sec·10⁹ + nanosec).
//!
//! Corrupt payloads are errors with the topic and the byte offset, never panics; no
//! allocation is sized by a length field of the payload. [`Decoder::leaves`] lists the
//! numeric leaves of a schema for `inspect`.

pub mod cdr;
pub mod json;
pub mod path;
pub mod protobuf;
pub mod ros2msg;

use std::path::Path;

use serde::Serialize;

use crate::error::Error;

/// What an MCAP channel says about its messages: the inputs a [`Decoder`] is built from.
#[derive(Debug, Clone, Copy)]
pub struct ChannelSchema<'a> {
    pub topic: &'a str,
    pub message_encoding: &'a str,
    /// Empty when the channel has no schema.
    pub schema_name: &'a str,
    pub schema_encoding: &'a str,
    pub schema_data: &'a [u8],
}

impl<'a> ChannelSchema<'a> {
    /// The schema of an `mcap` crate channel.
    pub fn of(channel: &'a mcap::Channel<'_>) -> ChannelSchema<'a> {
        let (name, enc, data): (&str, &str, &[u8]) = match &channel.schema {
            Some(s) => (&s.name, &s.encoding, &s.data),
            None => ("", "", &[]),
        };
        ChannelSchema {
            topic: &channel.topic,
            message_encoding: &channel.message_encoding,
            schema_name: name,
            schema_encoding: enc,
            schema_data: data,
        }
    }
}

/// The message encodings lapmcap decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    Json,
    Cdr,
    Protobuf,
}

/// A failure to build a decoder, compile a path or decode a message. Each names the
/// channel's topic; [`DecodeError::into_error`] makes it an [`Error::Input`] of a file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The channel's message encoding (or its schema encoding) is not one lapmcap reads.
    #[error("channel {topic}: {what} is not supported (lapmcap reads json, cdr with ros2msg schemas, protobuf)")]
    UnknownEncoding { topic: String, what: String },
    /// The schema record cannot be used (unparseable text or descriptors, missing types).
    #[error("channel {topic}: schema '{schema}': {msg}")]
    Schema {
        topic: String,
        schema: String,
        msg: String,
    },
    /// A map path that the schema does not have, or that does not end at a number.
    #[error("channel {topic}: field '{path}': {msg}")]
    Field {
        topic: String,
        path: String,
        msg: String,
    },
    /// A message whose bytes do not fit its schema.
    #[error("channel {topic}: corrupt message at byte {offset}: {msg}")]
    Payload {
        topic: String,
        offset: usize,
        msg: String,
    },
}

impl DecodeError {
    /// The topic of the channel at fault.
    pub fn topic(&self) -> &str {
        match self {
            DecodeError::UnknownEncoding { topic, .. }
            | DecodeError::Schema { topic, .. }
            | DecodeError::Field { topic, .. }
            | DecodeError::Payload { topic, .. } => topic,
        }
    }

    /// This error as a data fault of the file at `path` (exit code 2), one line.
    pub fn into_error(self, path: &Path) -> Error {
        let text = self.to_string();
        let field = format!("channel {}", self.topic());
        let msg = text
            .strip_prefix(&format!("{field}: "))
            .unwrap_or(&text)
            .to_string();
        Error::input(path, field, msg)
    }
}

/// The type of a numeric leaf, as its schema spells it (`float64`, `uint32`, `double`,
/// `sint64`, `bool`, `enum`, …; `number` for JSON).
pub type LeafType = &'static str;

/// One numeric leaf of a schema. Array levels appear as `*` segments in `path`
/// (`pose.covariance.*`), with their lengths in `dims` (`None`: variable length).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Leaf {
    pub path: String,
    #[serde(rename = "type")]
    pub ty: LeafType,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub dims: Vec<Option<usize>>,
}

impl Leaf {
    /// The path with every array level at element 0, as a map would name it.
    pub fn first_element(&self) -> String {
        self.path
            .split('.')
            .map(|s| if s == "*" { "0" } else { s })
            .collect::<Vec<_>>()
            .join(".")
    }
}

/// The schema-specific part of a decoder.
#[derive(Debug)]
enum Kind {
    Json,
    Cdr(cdr::CdrSchema),
    Protobuf(protobuf::ProtoSchema),
}

/// The decoder of one channel, built once from its encoding and schema.
#[derive(Debug)]
pub struct Decoder {
    topic: String,
    schema_name: String,
    kind: Kind,
}

impl Decoder {
    /// The decoder for a channel: `json` (any schema), `cdr` with a `ros2msg` schema,
    /// `protobuf` with a `protobuf` (FileDescriptorSet) schema. Anything else is
    /// [`DecodeError::UnknownEncoding`].
    pub fn new(ch: &ChannelSchema<'_>) -> Result<Decoder, DecodeError> {
        let unknown = |what: String| DecodeError::UnknownEncoding {
            topic: ch.topic.to_string(),
            what,
        };
        let kind = match ch.message_encoding {
            "json" => Kind::Json,
            "cdr" => match ch.schema_encoding {
                "ros2msg" => Kind::Cdr(cdr::CdrSchema::parse(ch)?),
                other => {
                    return Err(unknown(format!(
                        "cdr with schema encoding '{other}' (only ros2msg schemas are read)"
                    )))
                }
            },
            "protobuf" => match ch.schema_encoding {
                "protobuf" => Kind::Protobuf(protobuf::ProtoSchema::parse(ch)?),
                other => {
                    return Err(unknown(format!(
                        "protobuf with schema encoding '{other}' (a FileDescriptorSet 'protobuf' schema is needed)"
                    )))
                }
            },
            other => return Err(unknown(format!("message encoding '{other}'"))),
        };
        Ok(Decoder {
            topic: ch.topic.to_string(),
            schema_name: ch.schema_name.to_string(),
            kind,
        })
    }

    pub fn topic(&self) -> &str {
        &self.topic
    }

    pub fn schema_name(&self) -> &str {
        &self.schema_name
    }

    pub fn encoding(&self) -> Encoding {
        match self.kind {
            Kind::Json => Encoding::Json,
            Kind::Cdr(_) => Encoding::Cdr,
            Kind::Protobuf(_) => Encoding::Protobuf,
        }
    }

    /// Every numeric leaf of the schema, in schema order (recursive protobuf types are
    /// followed to a bounded depth). JSON channels have no schema to list: use
    /// [`json::leaves_of_message`] on a message.
    pub fn leaves(&self) -> Vec<Leaf> {
        match &self.kind {
            Kind::Json => Vec::new(),
            Kind::Cdr(s) => s.leaves(),
            Kind::Protobuf(s) => s.leaves(),
        }
    }

    /// Resolves `fields` (dotted paths, in the order [`Extractor::extract`] fills its
    /// output) and an optional `time_field` (a time message such as `header.stamp`:
    /// integer seconds and nanoseconds) against the schema. For JSON the paths are only
    /// split: a field missing from a message is `None` then.
    pub fn compile(
        &self,
        fields: &[&str],
        time_field: Option<&str>,
    ) -> Result<Extractor, DecodeError> {
        let kind = match &self.kind {
            Kind::Json => {
                ExtractKind::Json(json::JsonPlan::compile(&self.topic, fields, time_field)?)
            }
            Kind::Cdr(s) => ExtractKind::Cdr(s.compile(&self.topic, fields, time_field)?),
            Kind::Protobuf(s) => {
                ExtractKind::Protobuf(s.compile(&self.topic, fields, time_field)?)
            }
        };
        Ok(Extractor {
            topic: self.topic.clone(),
            n: fields.len(),
            kind,
        })
    }
}

#[derive(Debug)]
enum ExtractKind {
    Json(json::JsonPlan),
    Cdr(cdr::CdrPlan),
    Protobuf(protobuf::ProtoPlan),
}

/// The compiled field paths of one channel: pulls them out of a message in one pass.
#[derive(Debug)]
pub struct Extractor {
    topic: String,
    n: usize,
    kind: ExtractKind,
}

impl Extractor {
    /// The number of fields [`Extractor::extract`] fills.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Decodes one message: `values[i]` receives field `i` of [`Decoder::compile`]
    /// (`None` where the message does not have it: an array element beyond its length,
    /// a JSON key that is absent or not a number). Returns the time field in ns since
    /// the epoch of its clock, when one was compiled (and, for JSON, present).
    /// `values` must have [`Extractor::len`] entries.
    pub fn extract(
        &self,
        data: &[u8],
        values: &mut [Option<f64>],
    ) -> Result<Option<i64>, DecodeError> {
        if values.len() != self.n {
            return Err(DecodeError::Field {
                topic: self.topic.clone(),
                path: String::new(),
                msg: format!(
                    "extract was given {} value slots for {} fields",
                    values.len(),
                    self.n
                ),
            });
        }
        let r = match &self.kind {
            ExtractKind::Json(p) => p.extract(data, values),
            ExtractKind::Cdr(p) => p.extract(data, values),
            ExtractKind::Protobuf(p) => p.extract(data, values),
        };
        r.map_err(|(offset, msg)| DecodeError::Payload {
            topic: self.topic.clone(),
            offset,
            msg,
        })
    }
}

/// A payload fault: (byte offset, what is wrong).
pub(crate) type Fault = (usize, String);

/// Nanoseconds from integer seconds and nanoseconds, or a fault when out of range.
pub(crate) fn stamp_ns(sec: i64, nsec: i64, at: usize) -> Result<i64, Fault> {
    sec.checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(nsec))
        .ok_or_else(|| (at, format!("time stamp {sec} s {nsec} ns is out of range")))
}

/// The names of a time message's second and nanosecond fields that lapmcap knows.
pub(crate) const SEC_NAMES: [&str; 3] = ["sec", "secs", "seconds"];
pub(crate) const NSEC_NAMES: [&str; 5] = ["nanosec", "nsec", "nanos", "nanoseconds", "nsecs"];
