//! Build script: generates `orient_wire::pb` from `proto/orient.proto` with protox
//! (a pure-Rust protobuf compiler, so no system `protoc` is needed) and prost-build.
//!
//! It also writes the encoded `FileDescriptorSet` next to the generated code, so the
//! crate can expose it (`pb::FILE_DESCRIPTOR_SET`) and tests can check it for drift.

use std::{env, error::Error, fs, path::PathBuf};

use prost::Message as _;

fn main() -> Result<(), Box<dyn Error>> {
    let manifest_dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR")?);
    let proto_dir = manifest_dir.join("../../proto");
    let proto_file = proto_dir.join("orient.proto");
    println!("cargo:rerun-if-changed={}", proto_file.display());
    println!("cargo:rerun-if-changed=build.rs");

    let fds = protox::compile([&proto_file], [&proto_dir])?;

    let out_dir = PathBuf::from(env::var("OUT_DIR")?);
    fs::write(out_dir.join("orient_descriptor.bin"), fds.encode_to_vec())?;

    prost_build::Config::new().compile_fds(fds)?;
    Ok(())
}
