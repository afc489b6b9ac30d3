//! Compiles `schemas/waveform_block.proto` and `schemas/truth_block.proto`
//! (with the well-known `google/protobuf/timestamp.proto` that protox
//! bundles, so no `protoc` is needed) into serialized
//! `google.protobuf.FileDescriptorSet`s in OUT_DIR. `src/record` embeds them
//! in the MCAP Schema records so that generic tools decode the waveform and
//! ground-truth messages without our code.

/// The checkout's commit (`git rev-parse HEAD`, 12 digits) as
/// `ROTORDAQ_GIT_COMMIT`, `unknown` outside a git checkout; rebuilt when
/// HEAD or a branch moves. A build without the checkout (a container's
/// build context, a source tarball) can give it in the environment
/// variable of that name.
fn git_commit() {
    println!("cargo:rerun-if-env-changed=ROTORDAQ_GIT_COMMIT");
    if let Ok(c) = std::env::var("ROTORDAQ_GIT_COMMIT")
        && !c.trim().is_empty()
    {
        println!("cargo:rustc-env=ROTORDAQ_GIT_COMMIT={}", c.trim());
        return;
    }
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=ROTORDAQ_GIT_COMMIT={commit}");
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
    }
    if let Some(dir) = git(&["rev-parse", "--git-common-dir"]) {
        println!("cargo:rerun-if-changed={dir}/refs/heads");
        println!("cargo:rerun-if-changed={dir}/packed-refs");
    }
}

fn main() {
    git_commit();
    let out = std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR");
    // one descriptor set per message schema, each with its imports
    for (proto, fds_name) in [
        ("waveform_block.proto", "waveform_block.fds"),
        ("truth_block.proto", "truth_block.fds"),
    ] {
        println!("cargo:rerun-if-changed=schemas/{proto}");
        let fds = protox::Compiler::new(["schemas"])
            .and_then(|mut c| {
                c.include_imports(true)
                    .include_source_info(false)
                    .open_file(proto)?;
                Ok(c.encode_file_descriptor_set())
            })
            .unwrap_or_else(|e| panic!("schemas/{proto}: {e}"));
        let path = std::path::Path::new(&out).join(fds_name);
        std::fs::write(&path, fds).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}
