//! The protobuf messages (waveform blocks, ground-truth blocks) and their
//! schemas.
//!
//! [`WaveformBlock`] and [`TruthBlock`] are written by hand with `prost`'s
//! derive (no code generation step) and mirror `schemas/waveform_block.proto`
//! and `schemas/truth_block.proto` field by field; the unit tests below check
//! them against the descriptor sets that `build.rs` compiles from those
//! files, so the two cannot drift apart silently.

/// Serialized `google.protobuf.FileDescriptorSet` of
/// `schemas/waveform_block.proto` and its import
/// `google/protobuf/timestamp.proto`, compiled by `build.rs` with protox. It is
/// the data of the MCAP Schema record (encoding `protobuf`).
pub const WAVEFORM_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/waveform_block.fds"));

/// Fully qualified message name: the MCAP Schema record's name.
pub const WAVEFORM_SCHEMA_NAME: &str = "rotordaq.WaveformBlock";

/// The `.proto` source, for documentation and for tools that want the text.
pub const WAVEFORM_PROTO: &str = include_str!("../../schemas/waveform_block.proto");

/// One block of consecutive raw samples of one channel (see the `.proto`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct WaveformBlock {
    /// Acquisition time of `codes[0]`.
    #[prost(message, optional, tag = "1")]
    pub t0: Option<prost_types::Timestamp>,
    /// Sample interval, s.
    #[prost(double, tag = "2")]
    pub dt: f64,
    /// Sample index of `codes[0]` since the run start.
    #[prost(uint64, tag = "3")]
    pub first_index: u64,
    /// `"s16le"`, `"s32le"`, `"f32le"` or `"f64le"`.
    #[prost(string, tag = "4")]
    pub format: String,
    /// Raw ADC codes, little-endian, packed per `format`.
    #[prost(bytes = "vec", tag = "5")]
    pub codes: Vec<u8>,
    /// value = offset + scale * code.
    #[prost(double, tag = "6")]
    pub scale: f64,
    #[prost(double, tag = "7")]
    pub offset: f64,
    #[prost(string, tag = "8")]
    pub unit: String,
    #[prost(string, tag = "9")]
    pub channel: String,
}

/// Serialized `google.protobuf.FileDescriptorSet` of
/// `schemas/truth_block.proto`, compiled by `build.rs`: the data of the
/// `/truth/nodes`, `/truth/pedestal` and `/truth/contacts` Schema record.
pub const TRUTH_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/truth_block.fds"));

/// Fully qualified name of the ground-truth block message.
pub const TRUTH_SCHEMA_NAME: &str = "rotordaq.TruthBlock";

/// The ground-truth `.proto` source.
pub const TRUTH_PROTO: &str = include_str!("../../schemas/truth_block.proto");

/// One block of consecutive ground-truth samples of several signals (see
/// `schemas/truth_block.proto`): sample `k` is at `t0 + k dt`, s since the
/// run start.
#[derive(Clone, PartialEq, prost::Message)]
pub struct TruthBlock {
    /// Time of sample 0, s since the run start.
    #[prost(double, tag = "1")]
    pub t0: f64,
    /// Sample interval, s.
    #[prost(double, tag = "2")]
    pub dt: f64,
    /// Run-wide index of sample 0.
    #[prost(uint64, tag = "3")]
    pub first_index: u64,
    /// Samples per signal.
    #[prost(uint32, tag = "4")]
    pub count: u32,
    #[prost(message, repeated, tag = "5")]
    pub signals: Vec<TruthSignal>,
}

/// One signal of a [`TruthBlock`]: its identity and its `count` samples.
#[derive(Clone, PartialEq, prost::Message)]
pub struct TruthSignal {
    /// Unique within the topic, e.g. `13.x`, `inner_roller_pedestal.B.lift`.
    #[prost(string, tag = "1")]
    pub name: String,
    /// `m`, `rad`; empty for a categorical signal.
    #[prost(string, tag = "2")]
    pub unit: String,
    #[prost(double, repeated, tag = "3")]
    pub values: Vec<f64>,
    /// Categorical signal: value `i` means `levels[i]`.
    #[prost(string, repeated, tag = "4")]
    pub levels: Vec<String>,
    /// Global model node number (`/truth/nodes`), else 0.
    #[prost(uint32, tag = "5")]
    pub node: u32,
    #[prost(string, tag = "6")]
    pub pedestal: String,
    /// `A` or `B` (`/truth/contacts`).
    #[prost(string, tag = "7")]
    pub edge: String,
    /// `x`, `y`, `zx`, `zy`, `theta`, `lift` or `regime`.
    #[prost(string, tag = "8")]
    pub quantity: String,
}

impl WaveformBlock {
    /// Decodes integer `codes` per `format` (`None` for a float or unknown
    /// format, or a byte count that is not a whole number of samples).
    pub fn decode_codes(&self) -> Option<Vec<i32>> {
        let format = super::SampleFormat::from_name(&self.format)?;
        if format.is_float() || !self.codes.len().is_multiple_of(format.width()) {
            return None;
        }
        Some(
            self.codes
                .chunks_exact(format.width())
                .map(|c| match c {
                    [a, b] => i16::from_le_bytes([*a, *b]) as i32,
                    [a, b, c, d] => i32::from_le_bytes([*a, *b, *c, *d]),
                    _ => unreachable!("width is 2 or 4"),
                })
                .collect(),
        )
    }

    /// Number of samples (`None` for an unknown format or a byte count that
    /// is not a whole number of samples).
    pub fn sample_count(&self) -> Option<usize> {
        let width = super::SampleFormat::from_name(&self.format)?.width();
        self.codes
            .len()
            .is_multiple_of(width)
            .then(|| self.codes.len() / width)
    }

    /// The stored samples as numbers, any format (integer codes, or the
    /// f32le/f64le samples).
    pub fn samples(&self) -> Option<Vec<f64>> {
        use super::SampleFormat as F;
        let format = F::from_name(&self.format)?;
        let n = self.sample_count()?;
        let w = format.width();
        let mut out = Vec::with_capacity(n);
        for c in self.codes.chunks_exact(w) {
            out.push(match (format, c) {
                (F::S16Le, [a, b]) => i16::from_le_bytes([*a, *b]) as f64,
                (F::S32Le, &[a, b, c, d]) => i32::from_le_bytes([a, b, c, d]) as f64,
                (F::F32Le, &[a, b, c, d]) => f32::from_le_bytes([a, b, c, d]) as f64,
                (F::F64Le, c) => f64::from_le_bytes(c.try_into().ok()?),
                _ => return None,
            });
        }
        Some(out)
    }

    /// Engineering values `offset + scale * sample`.
    pub fn values(&self) -> Option<Vec<f64>> {
        let mut v = self.samples()?;
        for x in &mut v {
            *x = self.offset + self.scale * *x;
        }
        Some(v)
    }

    /// Appends the engineering values to `out` (nothing for an undecodable
    /// block), without intermediate vectors for the common s16le case.
    pub fn values_into(&self, out: &mut Vec<f64>) {
        if self.format == "s16le" && self.codes.len().is_multiple_of(2) {
            let (scale, offset) = (self.scale, self.offset);
            out.extend(
                self.codes
                    .chunks_exact(2)
                    .map(|c| offset + scale * f64::from(i16::from_le_bytes([c[0], c[1]]))),
            );
        } else if let Some(v) = self.values() {
            out.extend(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;
    use prost_types::field_descriptor_proto::Type;

    /// The hand-written struct matches the compiled `.proto`: same names,
    /// tags and wire types, and the set carries the Timestamp import.
    #[test]
    fn record_struct_matches_descriptor_set() {
        let fds = prost_types::FileDescriptorSet::decode(WAVEFORM_DESCRIPTOR_SET).unwrap();
        let names: Vec<&str> = fds.file.iter().map(|f| f.name()).collect();
        assert!(
            names.contains(&"google/protobuf/timestamp.proto"),
            "{names:?}"
        );
        let file = fds
            .file
            .iter()
            .find(|f| f.name() == "waveform_block.proto")
            .unwrap();
        assert_eq!(file.package(), "rotordaq");
        let msg = &file.message_type[0];
        assert_eq!(
            format!("{}.{}", file.package(), msg.name()),
            WAVEFORM_SCHEMA_NAME
        );
        let fields: Vec<(&str, i32, Type)> = msg
            .field
            .iter()
            .map(|f| (f.name(), f.number(), f.r#type()))
            .collect();
        let expected = [
            ("t0", 1, Type::Message),
            ("dt", 2, Type::Double),
            ("first_index", 3, Type::Uint64),
            ("format", 4, Type::String),
            ("codes", 5, Type::Bytes),
            ("scale", 6, Type::Double),
            ("offset", 7, Type::Double),
            ("unit", 8, Type::String),
            ("channel", 9, Type::String),
        ];
        assert_eq!(fields, expected);
        assert_eq!(msg.field[0].type_name(), ".google.protobuf.Timestamp");

        // And a message round-trips through prost.
        let m = WaveformBlock {
            t0: Some(prost_types::Timestamp {
                seconds: 3,
                nanos: 5,
            }),
            dt: 1e-3,
            first_index: 7,
            format: "s16le".into(),
            codes: vec![0xff, 0xff, 2, 0],
            scale: 0.5,
            offset: 1.0,
            unit: "V".into(),
            channel: "c".into(),
        };
        let back = WaveformBlock::decode(m.encode_to_vec().as_slice()).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.decode_codes(), Some(vec![-1, 2]));
        assert_eq!(back.values(), Some(vec![0.5, 2.0]));

        // Float formats decode as themselves; odd byte counts are refused.
        let mut f = m.clone();
        f.format = "f32le".into();
        f.codes = [1.5f32.to_le_bytes(), (-2.0f32).to_le_bytes()].concat();
        assert_eq!(f.decode_codes(), None);
        assert_eq!(f.values(), Some(vec![1.75, 0.0]));
        f.format = "f64le".into();
        f.codes = 0.1f64.to_le_bytes().to_vec();
        assert_eq!(f.sample_count(), Some(1));
        assert_eq!(f.samples(), Some(vec![0.1]));
        f.codes.pop();
        assert_eq!(f.values(), None);
    }

    /// The hand-written truth structs match `schemas/truth_block.proto`.
    #[test]
    fn truth_structs_match_descriptor_set() {
        let fds = prost_types::FileDescriptorSet::decode(TRUTH_DESCRIPTOR_SET).unwrap();
        let file = fds
            .file
            .iter()
            .find(|f| f.name() == "truth_block.proto")
            .unwrap();
        assert_eq!(file.package(), "rotordaq");
        let fields = |name: &str| -> Vec<(String, i32, Type, bool)> {
            let msg = file.message_type.iter().find(|m| m.name() == name).unwrap();
            msg.field
                .iter()
                .map(|f| {
                    let repeated =
                        f.label() == prost_types::field_descriptor_proto::Label::Repeated;
                    (f.name().to_string(), f.number(), f.r#type(), repeated)
                })
                .collect()
        };
        let own = |v: &[(&str, i32, Type, bool)]| -> Vec<(String, i32, Type, bool)> {
            v.iter()
                .map(|&(n, k, t, r)| (n.to_string(), k, t, r))
                .collect()
        };
        assert_eq!(
            format!("rotordaq.{}", file.message_type[0].name()),
            TRUTH_SCHEMA_NAME
        );
        assert_eq!(
            fields("TruthBlock"),
            own(&[
                ("t0", 1, Type::Double, false),
                ("dt", 2, Type::Double, false),
                ("first_index", 3, Type::Uint64, false),
                ("count", 4, Type::Uint32, false),
                ("signals", 5, Type::Message, true),
            ])
        );
        assert_eq!(
            fields("TruthSignal"),
            own(&[
                ("name", 1, Type::String, false),
                ("unit", 2, Type::String, false),
                ("values", 3, Type::Double, true),
                ("levels", 4, Type::String, true),
                ("node", 5, Type::Uint32, false),
                ("pedestal", 6, Type::String, false),
                ("edge", 7, Type::String, false),
                ("quantity", 8, Type::String, false),
            ])
        );
        let m = TruthBlock {
            t0: 0.25,
            dt: 1e-4,
            first_index: 2500,
            count: 2,
            signals: vec![TruthSignal {
                name: "p.A.regime".into(),
                values: vec![0.0, 2.0],
                levels: vec!["contact".into(), "lifted".into(), "capped".into()],
                pedestal: "p".into(),
                edge: "A".into(),
                quantity: "regime".into(),
                ..TruthSignal::default()
            }],
        };
        let bytes = m.encode_to_vec();
        assert_eq!(TruthBlock::decode(bytes.as_slice()).unwrap(), m);
        // proto3 packs the repeated doubles: tag, length, 16 bytes
        let values = [0x1a, 16];
        assert!(bytes.windows(2).any(|w| w == values), "{bytes:?}");
    }
}
