//! Compiles proto/tal/v1/*.proto with the protoc that ships inside protoc-bin-vendored, so no
//! system protoc is needed, and keeps the file descriptor set for server reflection.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let protos = ["tal/v1/scene.proto", "tal/v1/house.proto"];
    for proto in protos {
        println!("cargo:rerun-if-changed={proto}");
    }
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let mut config = tonic_prost_build::Config::new();
    config.protoc_executable(protoc_bin_vendored::protoc_bin_path()?);
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("tal_v1_descriptor.bin"))
        .bytes(".tal.v1")
        .compile_with_config(config, &protos, &["."])?;
    Ok(())
}
