//! JSON Schemas of the messages lapmcap reads and writes, embedded at compile time from
//! `schemas/` so the binary needs no files beside it.

/// Schema name of the canonical input message.
pub const VEHICLE_TELEMETRY: &str = "lapmcap.VehicleTelemetry";

/// JSON Schema of `lapmcap.VehicleTelemetry`.
pub const VEHICLE_TELEMETRY_JSON: &str = include_str!("../schemas/lapmcap.VehicleTelemetry.json");

/// Every embedded schema as (name, encoding, text).
pub fn all() -> Vec<(&'static str, &'static str, &'static str)> {
    vec![(VEHICLE_TELEMETRY, "jsonschema", VEHICLE_TELEMETRY_JSON)]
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
