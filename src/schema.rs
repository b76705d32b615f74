//! JSON Schemas of the messages lapmcap reads and writes, embedded at compile time from
//! `schemas/` so the binary needs no files beside it, and the message encodings lapmcap
//! writes.

use serde::Serialize;

/// Schema name of the canonical input message.
pub const VEHICLE_TELEMETRY: &str = "lapmcap.VehicleTelemetry";

/// JSON Schema of `lapmcap.VehicleTelemetry`.
pub const VEHICLE_TELEMETRY_JSON: &str = include_str!("../schemas/lapmcap.VehicleTelemetry.json");

/// Every embedded schema as (name, encoding, text).
pub fn all() -> Vec<(&'static str, &'static str, &'static str)> {
    vec![(VEHICLE_TELEMETRY, "jsonschema", VEHICLE_TELEMETRY_JSON)]
}

/// The message encoding of the channels lapmcap writes (its `/lapmcap/*` outputs, the
/// topics of a converted logger file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutputEncoding {
    /// Protobuf with the FileDescriptorSet in the schema records (Foxglove, Rerun).
    Protobuf,
    /// JSON with JSON Schemas.
    Json,
}

impl OutputEncoding {
    /// The names on the command line.
    pub const NAMES: [&'static str; 2] = ["protobuf", "json"];
}

impl std::fmt::Display for OutputEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            OutputEncoding::Protobuf => "protobuf",
            OutputEncoding::Json => "json",
        })
    }
}

impl std::str::FromStr for OutputEncoding {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "protobuf" => Ok(OutputEncoding::Protobuf),
            "json" => Ok(OutputEncoding::Json),
            _ => Err(format!(
                "unknown output encoding '{s}' (expected protobuf or json)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn schemas_are_valid_json() {
        for (name, _, text) in super::all() {
            let v: serde_json::Value =
                serde_json::from_str(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(v["title"], name);
        }
    }
}
