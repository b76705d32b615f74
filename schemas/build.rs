//! Compiles `schemas/lapmcap.proto` without protoc: protox parses it into a
//! FileDescriptorSet (embedded in the binary for the MCAP schema records) and prost-build
//! generates the Rust message types from that set.

fn main() {
    println!("cargo:rerun-if-changed=schemas/lapmcap.proto");
    let fds = match protox::compile(["lapmcap.proto"], ["schemas"]) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("schemas/lapmcap.proto: {e}");
            std::process::exit(1);
        }
    };
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into()));
    let bytes = prost::Message::encode_to_vec(&fds);
    if let Err(e) = std::fs::write(out.join("lapmcap_fds.bin"), bytes) {
        eprintln!("writing the descriptor set: {e}");
        std::process::exit(1);
    }
    let mut cfg = prost_build::Config::new();
    cfg.type_attribute(".", "#[derive(serde::Serialize)]");
    // Optional fields (absent on the measured lap) are left out of the JSON form.
    for f in [
        "throttle",
        "engine_power_w",
        "mguk_power_w",
        "mguh_power_w",
        "brake_power_w",
        "battery_power_w",
        "fuel_power_w",
        "battery_energy_j",
        "fuel_energy_j",
    ] {
        cfg.field_attribute(
            format!("lapmcap.LapNode.{f}"),
            "#[serde(skip_serializing_if = \"Option::is_none\")]",
        );
    }
    if let Err(e) = cfg.compile_fds(fds) {
        eprintln!("generating protobuf types: {e}");
        std::process::exit(1);
    }
}
