//! Fuzz target: the whole MCAP read path on arbitrary bytes. Scans the
//! input with `Recording::from_bytes` (framing, chunk decompression, record
//! parsing, protobuf and JSON decoding), then reads every waveform back on
//! demand, and streams all channels block by block as `analyze` does
//! (summary-indexed chunks decompressed only there). Any panic or abort is a finding (libFuzzer's panic hook aborts
//! before `catch_unwind` in the reader can contain it, so panics inside the
//! `mcap` crate would be found too).
//!
//! Run from `fuzz/`: `cargo fuzz run -s none read_recording` (see
//! fuzz/Cargo.toml).

#![no_main]

use libfuzzer_sys::fuzz_target;
use rotordaq::recording::Recording;

fuzz_target!(|data: &[u8]| {
    if let Ok(rec) = Recording::from_bytes(data, "fuzz.mcap") {
        for w in &rec.waveforms {
            let _ = rec.waveform(&w.topic);
            let _ = rec.block_scale(&w.topic);
        }
        let _ = rec.is_simulated();
        let names: Vec<&str> = rec.waveforms.iter().map(|w| w.topic.as_str()).collect();
        let mut values = Vec::new();
        let _ = rec.stream_blocks(&names, |_, b| {
            values.clear();
            b.values_into(0..b.len(), &mut values);
            true
        });
    }
});
