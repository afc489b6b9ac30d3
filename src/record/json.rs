//! JSON text written by hand into a byte buffer, with the bytes
//! `serde_json::to_writer` gives for the same document (compact, numbers
//! through serde_json's own [`Formatter`], non-finite numbers as `null`,
//! strings escaped by serde_json): for messages sent a hundred thousand
//! times a run, without building a value or a struct of vectors per message.
//! The caller writes the members in the order serde would (a derived struct:
//! field order; a `serde_json::Value` map: sorted keys).

use serde_json::ser::{CompactFormatter, Formatter};

/// Appends to a `Vec<u8>`; every method returns `self` to chain.
pub struct JsonText<'a>(pub &'a mut Vec<u8>);

impl JsonText<'_> {
    /// Appends bytes as they are (punctuation, a key with its quotes and
    /// colon, a string serialized once by [`quoted`]).
    #[inline]
    pub fn raw(&mut self, s: &[u8]) -> &mut Self {
        self.0.extend_from_slice(s);
        self
    }

    /// Appends a number as serde_json writes an `f64`: the shortest text
    /// that reads back to the same bits, `null` if not finite.
    #[inline]
    pub fn f64(&mut self, v: f64) -> &mut Self {
        // writing into a Vec cannot fail
        let _ = if v.is_finite() {
            CompactFormatter.write_f64(self.0, v)
        } else {
            CompactFormatter.write_null(self.0)
        };
        self
    }

    /// Appends an unsigned integer as serde_json writes it.
    #[inline]
    pub fn u64(&mut self, v: u64) -> &mut Self {
        let _ = CompactFormatter.write_u64(self.0, v);
        self
    }
}

/// `s` as a JSON string, quoted and escaped by serde_json (to serialize a
/// name once and append it to every message with [`JsonText::raw`]).
pub fn quoted(s: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(s.len() + 2);
    // a &str always serializes
    let _ = serde_json::to_writer(&mut out, s);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Numbers that exercise every branch of the float formatting: signed
    /// zeros, subnormals, the extremes, the switches between plain and
    /// exponent notation (1e-7 / 1e-5, 1e15 / 1e16 / 1e21), integer values,
    /// and the non-finite ones serde_json writes as `null`.
    fn awkward() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1.0 / 3.0,
            -2.5e-5,
            1e-300,
            -1e-300,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0,
            5e-324,
            -5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            1e-7,
            1.5e-7,
            1e-5,
            123456.0,
            1e15,
            1e16,
            9007199254740993.0,
            1e21,
            1e22,
            -1.2345678901234567e21,
            4200.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        // and a sweep of magnitudes with full 17-digit mantissas
        let mut x = std::f64::consts::PI * 1e-320;
        while x < 1e300 {
            v.extend([x, -x, x.trunc()]);
            x *= 1234.5678;
        }
        v
    }

    #[test]
    fn json_numbers_are_serde_json_bytes() {
        for v in awkward() {
            let mut ours = Vec::new();
            JsonText(&mut ours).f64(v);
            assert_eq!(
                String::from_utf8_lossy(&ours),
                serde_json::to_string(&v).unwrap(),
                "{v:e}"
            );
            // the same through a Value (json!), as /truth/impacts is built
            assert_eq!(ours, serde_json::to_vec(&serde_json::json!(v)).unwrap());
        }
        for n in [0u64, 7, 13, 255, 65536, u32::MAX as u64, u64::MAX] {
            let mut ours = Vec::new();
            JsonText(&mut ours).u64(n);
            assert_eq!(ours, serde_json::to_vec(&n).unwrap());
        }
    }

    #[test]
    fn json_quoted_escapes_as_serde_json() {
        for s in [
            "inner_roller_pedestal",
            "",
            "a\"b\\c",
            "tab\there\n",
            "\u{1}\u{7f}é✓",
        ] {
            let q = quoted(s);
            assert_eq!(q, serde_json::to_vec(s).unwrap());
            let back: String = serde_json::from_slice(&q).unwrap();
            assert_eq!(back, s);
        }
    }

    #[test]
    fn json_document_reads_back() {
        // a whole document assembled from the pieces parses to its values
        let mut buf = Vec::new();
        let name = quoted("p\"1");
        JsonText(&mut buf)
            .raw(b"{\"a\":")
            .f64(-0.0)
            .raw(b",\"b\":")
            .raw(&name)
            .raw(b",\"c\":")
            .f64(f64::NAN)
            .raw(b",\"d\":")
            .u64(13)
            .raw(b"}");
        let v: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["a"].as_f64().map(f64::to_bits), Some((-0.0f64).to_bits()));
        assert_eq!(v["b"], "p\"1");
        assert!(v["c"].is_null());
        assert_eq!(v["d"], 13);
    }
}
