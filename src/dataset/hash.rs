//! sha256 helpers: file checksums and the keyed derivations behind run
//! seeds, random axis streams, splits and shards.

use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

/// Lower-case hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Lower-case hex sha256 of a file's contents.
pub fn file_sha256(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// 32 bytes derived from (sweep seed, run id, purpose): sha256 of
/// `"rotordaq-dataset\0" || seed (u64 LE) || id || "\0" || purpose`.
pub fn derive(seed: u64, id: &str, purpose: &str) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(b"rotordaq-dataset\0");
    h.update(seed.to_le_bytes());
    h.update(id.as_bytes());
    h.update(b"\0");
    h.update(purpose.as_bytes());
    h.finalize().into()
}

/// The first 8 bytes (LE) of a derivation.
pub fn u64_of(d: [u8; 32]) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&d[..8]);
    u64::from_le_bytes(b)
}

/// The first 8 bytes with the top bit cleared (fits a TOML integer).
pub fn u63(d: [u8; 32]) -> u64 {
    u64_of(d) & (i64::MAX as u64)
}

/// The top 53 bits of `x` as a float in `[0, 1)`.
pub fn unit_interval(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_abc() {
        // FIPS 180-2 appendix B.1.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
