//! Compiles `schemas/waveform_block.proto` (with the well-known
//! `google/protobuf/timestamp.proto` that protox bundles, so no `protoc` is
//! needed) into a serialized `google.protobuf.FileDescriptorSet` in OUT_DIR.
//! `src/record` embeds it in the MCAP Schema record so that generic tools
//! decode the waveform messages without our code.

fn main() {
    println!("cargo:rerun-if-changed=schemas/waveform_block.proto");
    let out = std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR");
    let fds = protox::Compiler::new(["schemas"])
        .and_then(|mut c| {
            c.include_imports(true)
                .include_source_info(false)
                .open_file("waveform_block.proto")?;
            Ok(c.encode_file_descriptor_set())
        })
        .unwrap_or_else(|e| panic!("schemas/waveform_block.proto: {e}"));
    let path = std::path::Path::new(&out).join("waveform_block.fds");
    std::fs::write(&path, fds).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}
