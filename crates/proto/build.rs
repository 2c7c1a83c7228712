//! Generates the `tpmddn.v1` messages, clients and servers from `proto/tpmddn/v1/*.proto`
//! without a `protoc` binary: protox parses the files, tonic-prost-build generates the code, and
//! the encoded file descriptor set is written next to it for gRPC reflection.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::{env, fs};

use prost::Message;

fn main() -> Result<(), Box<dyn Error>> {
    let manifest_dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR")?);
    let proto_root = manifest_dir.join("..").join("..").join("proto");
    let package_dir = proto_root.join("tpmddn").join("v1");
    println!("cargo:rerun-if-changed={}", package_dir.display());

    let mut files = Vec::new();
    for entry in fs::read_dir(&package_dir)? {
        let path = entry?.path();
        if path.extension().and_then(|e| e.to_str()) == Some("proto") {
            println!("cargo:rerun-if-changed={}", path.display());
            files.push(relative_to(&path, &proto_root)?);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(format!("no .proto files in {}", package_dir.display()).into());
    }

    let fds = protox::compile(&files, [&proto_root])
        .map_err(|e| format!("compiling {}: {e:?}", package_dir.display()))?;

    let out_dir = PathBuf::from(env::var("OUT_DIR")?);
    fs::write(
        out_dir.join("tpmddn_v1_descriptor.bin"),
        fds.encode_to_vec(),
    )?;

    tonic_prost_build::configure()
        // Deterministic map order (instance types, capabilities) on the wire and in memory.
        .btree_map(".")
        // A frame's pixel buffers decode as views into the received message (no copy).
        .bytes(".tpmddn.v1.Frame")
        .bytes(".tpmddn.v1.View")
        // Prost's codec, reserving each message's length before encoding it (src/codec.rs).
        .codec_path("crate::codec::ReservingCodec")
        .emit_rerun_if_changed(false)
        .compile_fds(fds)?;
    Ok(())
}

/// `path` relative to `root`, with `/` separators, as protox expects import names.
fn relative_to(path: &Path, root: &Path) -> Result<String, Box<dyn Error>> {
    let rel = path.strip_prefix(root)?;
    let parts: Vec<&str> = rel
        .components()
        .map(|c| c.as_os_str().to_str().ok_or("non-UTF-8 proto path"))
        .collect::<Result<_, _>>()?;
    Ok(parts.join("/"))
}
