#!/usr/bin/env python3
"""Read a rotordaq MCAP recording with generic Python tools only.

Decodes the waveform topics with the protobuf schema stored in the file
(mcap-protobuf-support builds the message class from the Schema record's
FileDescriptorSet; no rotordaq code or generated module is used), the JSON
topics with a trivial JSON decoder, converts raw codes to engineering units
(value = offset + scale * code) and checks the recording for consistency:

* expected topics exist (--expect TOPIC, repeatable);
* per waveform block: dt > 0, a known format, len(codes) a whole number of
  samples, t0 == log_time == publish_time, blocks contiguous by first_index
  and t0 == t0(first block) + (first_index - first) * dt;
* each `<topic>/overall` message agrees with the mean, AC RMS and
  peak-to-peak recomputed from its block;
* per ground-truth block (rotordaq.TruthBlock, decoded with its stored
  schema too): every signal holds `count` values, blocks contiguous by
  first_index with the same signals, log_time == run start + t0;
* optionally (--compare WAVE=TRUTH:SIGNAL) a waveform against a ground-truth
  signal, e.g. `--compare /daq/dev1/disk1_x=/truth/nodes:13.x` (a JSON
  path such as `nodes[0].x` for a JSON truth topic of older files),
  interpolating the waveform at the truth times; --tolerance bounds the
  maximum absolute difference.

Usage: read_mcap.py FILE.mcap [--expect TOPIC ...] [--allow-truncated]
                    [--compare WAVE=TRUTH:SIGNAL ... [--tolerance X]]
Exits non-zero on any failed check. The functions (read_recording, check,
compare) are meant to be imported and extended.
"""

import argparse
import bisect
import json
import math
import re
import struct
import sys
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

WIDTH = {"s16le": 2, "s32le": 4}
STRUCT = {"s16le": "h", "s32le": "i"}


class JsonDecoderFactory(McapDecoderFactory):
    """Decodes `json` messages (schema encoding `jsonschema`)."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding == "json":
            return lambda data: json.loads(data)
        return None


@dataclass
class Block:
    """One decoded WaveformBlock."""

    log_time: int
    publish_time: int
    t0_ns: int
    dt: float
    first_index: int
    format: str
    codes: List[int]
    scale: float
    offset: float
    unit: str
    channel: str

    def values(self) -> List[float]:
        return [self.offset + self.scale * c for c in self.codes]


@dataclass
class Waveform:
    """All blocks of one waveform topic, in file order."""

    topic: str
    blocks: List[Block] = field(default_factory=list)

    def series(self, origin_ns: int = 0) -> Tuple[List[float], List[float]]:
        """(times in s from origin_ns, values in unit); the difference is
        taken in integer ns, so an absolute timeline loses no precision."""
        ts, vs = [], []
        for b in self.blocks:
            t0 = (b.t0_ns - origin_ns) * 1e-9
            ts.extend(t0 + k * b.dt for k in range(len(b.codes)))
            vs.extend(b.values())
        return ts, vs


@dataclass
class Recording:
    path: str
    truncated: bool = False
    error: Optional[str] = None
    channels: Dict[str, Tuple[str, str]] = field(default_factory=dict)  # topic -> (encoding, schema)
    waveforms: Dict[str, Waveform] = field(default_factory=dict)
    json_topics: Dict[str, List[Tuple[int, Any]]] = field(default_factory=dict)  # (log_time, obj)
    truth: Dict[str, List[Tuple[int, Any]]] = field(default_factory=dict)  # (log_time, TruthBlock)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    attachments: Dict[str, Tuple[str, bytes]] = field(default_factory=dict)

    def origin_ns(self) -> int:
        """The run's t = 0 on the file's timeline: `run` metadata
        `start_time_ns` (rotordaq simulate), else 0."""
        return int(self.metadata.get("run", {}).get("start_time_ns", "0"))


def _codes(fmt: str, data: bytes) -> Optional[List[int]]:
    if fmt not in WIDTH or len(data) % WIDTH[fmt]:
        return None
    return list(struct.unpack(f"<{len(data) // WIDTH[fmt]}{STRUCT[fmt]}", data))


def _add(rec: Recording, schema, channel, message, decoded) -> None:
    rec.channels[channel.topic] = (channel.message_encoding, schema.name if schema else "")
    if channel.message_encoding == "protobuf" and schema is not None and schema.name == "rotordaq.TruthBlock":
        rec.truth.setdefault(channel.topic, []).append((message.log_time, decoded))
    elif channel.message_encoding == "protobuf":
        m = decoded
        codes = _codes(m.format, m.codes)
        block = Block(
            message.log_time,
            message.publish_time,
            m.t0.seconds * 1_000_000_000 + m.t0.nanos,
            m.dt,
            m.first_index,
            m.format,
            codes if codes is not None else [],
            m.scale,
            m.offset,
            m.unit,
            m.channel,
        )
        if codes is None:
            block.format = f"{m.format}?{len(m.codes)}"  # flagged by check()
        rec.waveforms.setdefault(channel.topic, Waveform(channel.topic)).blocks.append(block)
    else:
        rec.json_topics.setdefault(channel.topic, []).append((message.log_time, decoded))


def read_recording(path: str, allow_truncated: bool = False) -> Recording:
    """Reads everything; with allow_truncated, a file without a summary
    (writer killed) is read linearly up to the first damaged record."""
    rec = Recording(path)
    factories = [DecoderFactory(), JsonDecoderFactory()]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=factories)
        try:
            summary = reader.get_summary()
        except McapError as e:  # no footer: a truncated file
            if not allow_truncated:
                raise
            summary, rec.truncated, rec.error = None, True, f"{type(e).__name__}: {e}"
        if summary is not None:
            for item in reader.iter_decoded_messages(log_time_order=False):
                _add(rec, *item)
            for m in reader.iter_metadata():
                rec.metadata[m.name] = dict(m.metadata)
            for a in reader.iter_attachments():
                rec.attachments[a.name] = (a.media_type, bytes(a.data))
            for ch in summary.channels.values():
                schema = summary.schemas.get(ch.schema_id)
                rec.channels.setdefault(ch.topic, (ch.message_encoding, schema.name if schema else ""))
            return rec
    if not allow_truncated:
        raise McapError(f"{path}: no summary section")
    # One linear pass over the records (chunks decompressed by StreamReader),
    # decoding with the same factories, until the damaged tail.
    schemas, channels, decoders = {}, {}, {}
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message):
                    ch = channels[r.channel_id]
                    schema = schemas.get(ch.schema_id)
                    if ch.id not in decoders:
                        decoders[ch.id] = next(
                            d for d in (x.decoder_for(ch.message_encoding, schema) for x in factories) if d
                        )
                    _add(rec, schema, ch, r, decoders[ch.id](r.data))
                elif isinstance(r, Metadata):
                    rec.metadata[r.name] = dict(r.metadata)
                elif isinstance(r, Attachment):
                    rec.attachments[r.name] = (r.media_type, bytes(r.data))
        except Exception as e:  # the damaged tail
            rec.error = f"{type(e).__name__}: {e}"
    return rec


def check(rec: Recording, expect: List[str]) -> List[str]:
    """Consistency checks; returns the failures."""
    bad = []
    for topic in expect:
        if topic not in rec.waveforms:
            bad.append(f"expected waveform topic {topic} missing")
    for topic, w in rec.waveforms.items():
        first = w.blocks[0]
        next_index = first.first_index
        for i, b in enumerate(w.blocks):
            where = f"{topic} block {i}"
            if not (b.dt > 0):
                bad.append(f"{where}: dt {b.dt}")
                continue
            if b.format not in WIDTH or not b.codes:
                bad.append(f"{where}: format {b.format!r} or empty codes")
                continue
            if not (b.log_time == b.publish_time == b.t0_ns):
                bad.append(f"{where}: t0 {b.t0_ns} vs log {b.log_time} publish {b.publish_time}")
            if b.first_index != next_index:
                bad.append(f"{where}: first_index {b.first_index}, expected {next_index}")
            # (from the first block, in integer ns: exact on an absolute timeline)
            want = (b.first_index - first.first_index) * b.dt * 1e9
            if abs((b.t0_ns - first.t0_ns) - want) > 1.0 + 1e-12 * abs(want):
                bad.append(f"{where}: t0 {b.t0_ns} ns, expected {first.t0_ns} + {want:.0f} from first_index and dt")
            if (b.scale, b.offset, b.unit, b.channel) != (first.scale, first.offset, first.unit, first.channel):
                bad.append(f"{where}: scale/offset/unit/channel changed")
            next_index = b.first_index + len(b.codes)
        overall = rec.json_topics.get(topic + "/overall")
        if overall is not None:
            by_time = {b.log_time: b for b in w.blocks}
            for log_time, o in overall:
                b = by_time.get(log_time)
                if b is None:
                    if not rec.truncated:
                        bad.append(f"{topic}/overall at {log_time}: no block")
                    continue
                v = b.values()
                mean = sum(v) / len(v)
                rms = math.sqrt(sum((x - mean) ** 2 for x in v) / len(v))
                p2p = max(v) - min(v)
                tol = 1e-9 * (abs(b.scale) * 2**31 + abs(b.offset))
                for name, want in (("mean", mean), ("rms", rms), ("peak_to_peak", p2p)):
                    if abs(o[name] - want) > tol:
                        bad.append(f"{topic}/overall at {log_time}: {name} {o[name]} != {want}")
                if o["count"] != len(v):
                    bad.append(f"{topic}/overall at {log_time}: count {o['count']} != {len(v)}")
    bad.extend(check_truth(rec))
    return bad


def check_truth(rec: Recording) -> List[str]:
    """Consistency of the ground-truth blocks; returns the failures."""
    bad = []
    origin = rec.origin_ns()
    for topic, blocks in rec.truth.items():
        names = [s.name for s in blocks[0][1].signals]
        next_index = blocks[0][1].first_index
        for i, (log_time, b) in enumerate(blocks):
            where = f"{topic} block {i}"
            if not (b.dt > 0) or b.count < 1:
                bad.append(f"{where}: dt {b.dt}, count {b.count}")
                continue
            if [s.name for s in b.signals] != names:
                bad.append(f"{where}: signals {[s.name for s in b.signals]}, the first block has {names}")
            for s in b.signals:
                if len(s.values) != b.count:
                    bad.append(f"{where}: signal {s.name} has {len(s.values)} values, count {b.count}")
                if s.levels and any(not (0 <= v < len(s.levels)) or v != int(v) for v in s.values):
                    bad.append(f"{where}: signal {s.name}: a value outside its levels {list(s.levels)}")
            if b.first_index != next_index:
                bad.append(f"{where}: first_index {b.first_index}, expected {next_index}")
            if abs(log_time - origin - b.t0 * 1e9) > 1.0:
                bad.append(f"{where}: log time {log_time} ns, t0 {b.t0} s from {origin} ns")
            next_index = b.first_index + b.count
    return bad


def truth_samples(rec: Recording, topic: str, path: str) -> List[Tuple[float, float]]:
    """(time s since the run start, value) of ground-truth signal `path` of
    `topic` (a JSON path into the messages of a JSON truth topic)."""
    if topic in rec.truth:
        out = []
        for _, b in rec.truth[topic]:
            s = next((s for s in b.signals if s.name == path), None)
            if s is None:
                raise KeyError(f"{topic}: no signal {path!r} (signals: {[x.name for x in b.signals]})")
            out.extend((b.t0 + k * b.dt, v) for k, v in enumerate(s.values))
        return out
    origin = rec.origin_ns()
    return [((t - origin) * 1e-9, float(json_path(o, path))) for t, o in rec.json_topics.get(topic, [])]


def json_path(obj: Any, path: str) -> Any:
    """`nodes[0].x` -> obj["nodes"][0]["x"]."""
    for part in path.split("."):
        m = re.fullmatch(r"([^\[\]]*)((?:\[\d+\])*)", part)
        if m is None:
            raise ValueError(f"bad path element {part!r}")
        if m.group(1):
            obj = obj[m.group(1)]
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            obj = obj[int(idx)]
    return obj


def compare(rec: Recording, wave_topic: str, truth_topic: str, path: str, delay: float = 0.0) -> Dict[str, float]:
    """Waveform (linearly interpolated) minus truth value at each truth
    sample's time inside the waveform's span. The waveform lags the
    truth by `delay` s (the group delay of the acquisition filters, stored in
    the `daq` metadata), so it is read at truth time + delay."""
    origin = rec.origin_ns()
    ts, vs = rec.waveforms[wave_topic].series(origin)
    diffs = []
    for t_truth, value in truth_samples(rec, truth_topic, path):
        t = t_truth + delay
        i = bisect.bisect_right(ts, t)
        if i == 0 or i >= len(ts):
            continue
        a = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        diffs.append(vs[i - 1] + a * (vs[i] - vs[i - 1]) - value)
    if not diffs:
        return {"n": 0, "max_abs": math.nan, "rms": math.nan}
    return {
        "n": len(diffs),
        "max_abs": max(abs(d) for d in diffs),
        "rms": math.sqrt(sum(d * d for d in diffs) / len(diffs)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mcap")
    ap.add_argument("--expect", action="append", default=[], help="waveform topic that must exist")
    ap.add_argument("--allow-truncated", action="store_true", help="read a file without summary")
    ap.add_argument("--compare", action="append", default=[], help="WAVE=TRUTH:SIGNAL (or :JSONPATH)")
    ap.add_argument("--tolerance", type=float, default=None, help="max |wave - truth| for --compare")
    ap.add_argument("--delay", type=float, default=0.0, help="waveform lag behind the truth, s (filter group delay)")
    args = ap.parse_args()

    try:
        rec = read_recording(args.mcap, args.allow_truncated)
    except McapError as e:
        print(f"{args.mcap}: cannot read ({type(e).__name__}: {e}); a file without summary "
              "(writer killed) needs --allow-truncated", file=sys.stderr)
        return 2
    print(f"{rec.path}{' (truncated: ' + str(rec.error) + ')' if rec.truncated else ''}")
    print("channels:")
    for topic, (enc, schema) in sorted(rec.channels.items()):
        n = len(rec.waveforms[topic].blocks) if topic in rec.waveforms else len(
            rec.truth.get(topic, rec.json_topics.get(topic, [])))
        print(f"  {topic:40s} {enc:9s} {schema:24s} {n} messages")
    for topic, w in sorted(rec.waveforms.items()):
        b = w.blocks[0]
        ts, vs = w.series(rec.origin_ns())
        mean = sum(vs) / len(vs)
        print(
            f"  {topic}: {b.channel} {b.format} dt={b.dt:g} s, {len(vs)} samples, "
            f"t {ts[0]:.6f}..{ts[-1]:.6f} s, first value {vs[0]:.6g} {b.unit}, mean {mean:.6g} {b.unit}"
        )
    for name, entries in sorted(rec.metadata.items()):
        flat = {k: v for k, v in entries.items() if k != "json"}
        print(f"metadata {name}: {flat}")
    for name, (media, data) in sorted(rec.attachments.items()):
        print(f"attachment {name}: {media}, {len(data)} bytes")

    bad = check(rec, args.expect)
    for spec in args.compare:
        m = re.fullmatch(r"([^=]+)=([^:]+):(.+)", spec)
        if m is None:
            bad.append(f"bad --compare {spec!r}")
            continue
        wave, truth, path = m.groups()
        if wave not in rec.waveforms:
            bad.append(f"--compare: no waveform {wave}")
            continue
        r = compare(rec, wave, truth, path, args.delay)
        print(f"compare {wave} with {truth}:{path}: {r}")
        if r["n"] == 0:
            bad.append(f"--compare {spec}: no truth samples inside the waveform")
        elif args.tolerance is not None and not (r["max_abs"] <= args.tolerance):
            bad.append(f"--compare {spec}: max |diff| {r['max_abs']} > {args.tolerance}")
    for b in bad:
        print("FAIL:", b)
    print("OK" if not bad else f"{len(bad)} check(s) failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
