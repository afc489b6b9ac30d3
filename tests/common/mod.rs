//! Helpers shared by the integration tests (`mod common;`).
#![allow(dead_code)]

use std::f64::consts::TAU;
use std::path::Path;

/// A seeded Gaussian source (PCG-style LCG + Box-Muller): the same numbers
/// on every machine.
pub struct Gauss(pub u64);

impl Gauss {
    /// Uniform in (0, 1).
    pub fn u(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn next(&mut self) -> f64 {
        (-2.0 * self.u().ln()).sqrt() * (TAU * self.u()).cos()
    }
}

/// Whether `../shared/real/<sub>` (next to the repository) is absent, as on
/// a fresh clone: the test then prints a notice and skips.
pub fn shared_absent(test: &str, sub: &str) -> bool {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/real")
        .join(sub);
    if dir.is_dir() {
        return false;
    }
    eprintln!(
        "skipped {test}: {} is absent (the real recordings are not in the repository; \
         the excerpts in tests/fixtures/real are tested instead)",
        dir.display()
    );
    true
}

/// (offset, opcode, body length) of an MCAP file's top-level records, up
/// to the footer (opcode 0x02).
pub fn records(bytes: &[u8]) -> Vec<(usize, u8, u64)> {
    let mut v = Vec::new();
    let mut p = 8;
    while p + 9 <= bytes.len() {
        let op = bytes[p];
        let n = u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap());
        v.push((p, op, n));
        if op == 0x02 {
            break;
        }
        p += 9 + n as usize;
    }
    v
}

/// Damages an MCAP file's middle chunk record (opcode 0x06): 40 bytes of
/// its compressed data flipped, past the chunk's header fields. Returns
/// the chunk record's offset.
pub fn damage_middle_chunk(bytes: &mut [u8]) -> usize {
    let chunks: Vec<usize> = records(bytes)
        .into_iter()
        .take_while(|&(_, op, _)| op != 0x0f)
        .filter(|&(_, op, _)| op == 0x06)
        .map(|(p, _, _)| p)
        .collect();
    let off = chunks[chunks.len() / 2];
    for b in &mut bytes[off + 9 + 60..off + 9 + 100] {
        *b ^= 0x5a;
    }
    off
}

/// A 16-bit waveform channel `/daq/dev1/NAME`: value = offset + scale * code.
pub fn s16_channel(
    name: &str,
    unit: &str,
    scale: f64,
    offset: f64,
    sample_rate: f64,
) -> rotordaq::record::WaveformChannel {
    rotordaq::record::WaveformChannel {
        topic: rotordaq::record::waveform_topic("dev1", name),
        name: name.into(),
        unit: unit.into(),
        scale,
        offset,
        format: rotordaq::record::SampleFormat::S16Le,
        sample_rate,
    }
}
