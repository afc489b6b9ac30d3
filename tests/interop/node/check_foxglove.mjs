// Reads a rotordaq MCAP log the way Foxglove does, with Foxglove's own
// open-source libraries: @mcap/core (indexed reader; zstd chunks through
// fzstd), the protobuf waveform blocks through protobufjs from the
// FileDescriptorSet stored in the file's Schema record, the JSON preview
// topics Foxglove's Plot panel draws, and the /log messages against the
// foxglove.Log JSON schema of @foxglove/schemas.
//
// usage: node check_foxglove.mjs FILE.mcap
// Prints one summary line and exits 0, or prints the first failure and
// exits 1.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import jsonschema from "@foxglove/schemas/jsonschema.js";

function fail(msg) {
  console.error(`foxglove interop: ${msg}`);
  process.exit(1);
}

const path = process.argv[2];
if (!path) fail("usage: node check_foxglove.mjs FILE.mcap");
const fh = await open(path, "r");
const size = BigInt((await fh.stat()).size);
const readable = {
  size: async () => size,
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await fh.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (buffer) => decompress(buffer) },
});

const byTopic = new Map();
for (const ch of reader.channelsById.values()) byTopic.set(ch.topic, ch);
const waveTopics = [...byTopic.values()].filter(
  (c) => reader.schemasById.get(c.schemaId)?.name === "rotordaq.WaveformBlock",
);
if (waveTopics.length === 0) fail("no rotordaq.WaveformBlock topic");
const schema = reader.schemasById.get(waveTopics[0].schemaId);
if (schema.encoding !== "protobuf") fail(`waveform schema encoding ${schema.encoding}`);
const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
const Block = root.lookupType("rotordaq.WaveformBlock");

// engineering values of every sample, by waveform topic: [t (s), value]
const series = new Map();
const previews = new Map();
const logs = [];
const decoder = new TextDecoder();
for await (const m of reader.readMessages()) {
  const ch = reader.channelsById.get(m.channelId);
  const t = Number(m.logTime) / 1e9;
  if (reader.schemasById.get(ch.schemaId)?.name === "rotordaq.WaveformBlock") {
    const b = Block.toObject(Block.decode(m.data), { longs: Number, bytes: Array, defaults: true });
    if (b.format !== "s16le" && b.format !== "s32le") fail(`${ch.topic}: format ${b.format}`);
    const w = b.format === "s16le" ? 2 : 4;
    const bytes = Uint8Array.from(b.codes);
    const view = new DataView(bytes.buffer);
    const out = series.get(ch.topic) ?? [];
    const t0 = Number(b.t0?.seconds ?? 0) + Number(b.t0?.nanos ?? 0) / 1e9;
    for (let k = 0; k * w < bytes.length; k++) {
      const code = w === 2 ? view.getInt16(k * w, true) : view.getInt32(k * w, true);
      out.push([t0 + k * b.dt, (b.offset ?? 0) + b.scale * code]);
    }
    series.set(ch.topic, out);
  } else if (ch.topic.endsWith("/preview")) {
    if (ch.messageEncoding !== "json") fail(`${ch.topic}: encoding ${ch.messageEncoding}`);
    const v = JSON.parse(decoder.decode(m.data)).value;
    if (typeof v !== "number") fail(`${ch.topic}: value is not a number`);
    const out = previews.get(ch.topic) ?? [];
    out.push([t, v]);
    previews.set(ch.topic, out);
  } else if (ch.topic === "/log") {
    const s = reader.schemasById.get(ch.schemaId);
    if (s.name !== "foxglove.Log" || s.encoding !== "jsonschema") fail(`/log schema ${s.name} ${s.encoding}`);
    logs.push([m.logTime, JSON.parse(decoder.decode(m.data))]);
  }
}

// previews: every waveform has one, 1/8 of its rate, and follows it
let previewSamples = 0;
for (const [topic, raw] of series) {
  const p = previews.get(`${topic}/preview`);
  if (!p) fail(`${topic}: no preview topic`);
  const meta = byTopic.get(`${topic}/preview`).metadata;
  const dec = Number(meta.get("decimation"));
  if (dec !== 8) fail(`${topic}/preview: decimation ${meta.get("decimation")}`);
  const want = Math.floor(raw.length / dec);
  if (p.length > want || p.length < want - 40) fail(`${topic}/preview: ${p.length} samples for ${raw.length}`);
  let mean = 0;
  for (const [, v] of raw) mean += v / raw.length;
  let ss = 0;
  for (const [, v] of raw) ss += (v - mean) ** 2 / raw.length;
  const dt = raw[1][0] - raw[0][0];
  let dd = 0;
  for (const [t, v] of p) {
    const k = Math.round((t - raw[0][0]) / dt);
    if (!raw[k]) fail(`${topic}/preview: sample at ${t} s outside the blocks (${raw[0][0]} .. ${raw[raw.length - 1][0]} s, ${raw.length})`);
    dd += (v - raw[k][1]) ** 2 / p.length;
  }
  // the probes' content lies mostly under the preview's 576 Hz band: the
  // preview is the samples less what lies above it
  const rel = Math.sqrt(dd / ss);
  if (topic.includes("prox") && !(rel < 0.1)) {
    fail(`${topic}/preview differs from the samples by ${rel} RMS of their AC RMS`);
  }
  if (topic.includes("prox")) console.log(`${topic}/preview: RMS difference ${rel.toFixed(4)} of the samples' AC RMS`);
  previewSamples += p.length;
}

// /log against foxglove.Log
const props = jsonschema.Log.properties;
for (const [logTime, msg] of logs) {
  for (const [k, v] of Object.entries(msg)) {
    const p = props[k];
    if (!p) fail(`/log: key ${k} is not in foxglove.Log`);
    if (p.type === "string" && typeof v !== "string") fail(`/log: ${k} not a string`);
    if (p.type === "integer" && !Number.isInteger(v)) fail(`/log: ${k} not an integer`);
  }
  if (!(msg.level >= 0 && msg.level <= 5)) fail(`/log: level ${msg.level}`);
  const ns = BigInt(msg.timestamp.sec) * 1000000000n + BigInt(msg.timestamp.nsec);
  if (ns !== logTime) fail(`/log: timestamp ${ns} is not the log time ${logTime}`);
}
if (logs.length < 2) fail(`/log: ${logs.length} messages`);
console.log(
  `foxglove interop: ${series.size} waveform channels, ${previewSamples} preview samples, ${logs.length} log messages`,
);
