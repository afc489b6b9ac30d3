// Reads a rotordaq MCAP log the way Foxglove does, with Foxglove's own
// open-source libraries: @mcap/core (indexed reader; zstd chunks through
// fzstd), the protobuf waveform blocks through protobufjs from the
// FileDescriptorSet stored in the file's Schema record, the JSON preview
// topics Foxglove's Plot panel draws, and the /log messages against the
// foxglove.Log JSON schema of @foxglove/schemas. Every log time is on the
// run's timeline (run metadata start_time_ns plus the run time); times are
// taken relative to it in BigInt ns before becoming numbers.
//
// With DIAGNOSIS.mcap (`rotordaq analyze FILE.mcap --foxglove-log ...`):
// also its /diagnosis foxglove.Log messages, which must lie on the same
// timeline and include a pedestal-looseness finding at WARNING or ERROR.
//
// usage: node check_foxglove.mjs FILE.mcap [DIAGNOSIS.mcap]
// Prints summary lines and exits 0, or prints the first failure and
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
const diagnosisPath = process.argv[3];
if (!path) fail("usage: node check_foxglove.mjs FILE.mcap [DIAGNOSIS.mcap]");

async function openMcap(file) {
  const fh = await open(file, "r");
  const size = BigInt((await fh.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  return McapIndexedReader.Initialize({
    readable,
    decompressHandlers: { zstd: (buffer) => decompress(buffer) },
  });
}

// One metadata record's entries (a Map), or undefined.
async function metadata(reader, name) {
  for await (const m of reader.readMetadata({ name })) return m.metadata;
  return undefined;
}

// A foxglove.Log message against @foxglove/schemas' foxglove.Log.
const props = jsonschema.Log.properties;
function checkLog(topic, logTime, msg) {
  for (const [k, v] of Object.entries(msg)) {
    const p = props[k];
    if (!p) fail(`${topic}: key ${k} is not in foxglove.Log`);
    if (p.type === "string" && typeof v !== "string") fail(`${topic}: ${k} not a string`);
    if (p.type === "integer" && !Number.isInteger(v)) fail(`${topic}: ${k} not an integer`);
  }
  if (!(msg.level >= 0 && msg.level <= 5)) fail(`${topic}: level ${msg.level}`);
  const ns = BigInt(msg.timestamp.sec) * 1000000000n + BigInt(msg.timestamp.nsec);
  if (ns !== logTime) fail(`${topic}: timestamp ${ns} is not the log time ${logTime}`);
}

const reader = await openMcap(path);
const run = await metadata(reader, "run");
if (!run?.get("start_time_ns")) fail("no run metadata start_time_ns");
const start = BigInt(run.get("start_time_ns"));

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
const truthPreview = [];
const logs = [];
const decoder = new TextDecoder();
let firstLog = null;
let lastLog = null;
for await (const m of reader.readMessages()) {
  const ch = reader.channelsById.get(m.channelId);
  if (m.logTime < start) fail(`${ch.topic}: log time ${m.logTime} before the run start ${start}`);
  if (firstLog === null || m.logTime < firstLog) firstLog = m.logTime;
  if (lastLog === null || m.logTime > lastLog) lastLog = m.logTime;
  const t = Number(m.logTime - start) / 1e9;
  if (reader.schemasById.get(ch.schemaId)?.name === "rotordaq.WaveformBlock") {
    const b = Block.toObject(Block.decode(m.data), { longs: Number, bytes: Array, defaults: true });
    if (b.format !== "s16le" && b.format !== "s32le") fail(`${ch.topic}: format ${b.format}`);
    const w = b.format === "s16le" ? 2 : 4;
    const bytes = Uint8Array.from(b.codes);
    const view = new DataView(bytes.buffer);
    const out = series.get(ch.topic) ?? [];
    const t0ns = BigInt(b.t0?.seconds ?? 0) * 1000000000n + BigInt(b.t0?.nanos ?? 0);
    if (t0ns !== m.logTime) fail(`${ch.topic}: t0 ${t0ns} ns is not the log time ${m.logTime}`);
    const t0 = Number(t0ns - start) / 1e9;
    for (let k = 0; k * w < bytes.length; k++) {
      const code = w === 2 ? view.getInt16(k * w, true) : view.getInt32(k * w, true);
      out.push([t0 + k * b.dt, (b.offset ?? 0) + b.scale * code]);
    }
    series.set(ch.topic, out);
  } else if (ch.topic === "/truth/preview") {
    if (ch.messageEncoding !== "json") fail(`${ch.topic}: encoding ${ch.messageEncoding}`);
    const o = JSON.parse(decoder.decode(m.data));
    for (const [k, v] of Object.entries(o)) {
      if (typeof v !== "number") fail(`${ch.topic}: ${k} is not a number`);
    }
    truthPreview.push([t, o]);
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

// the truth's preview: 1/8 of the 10 kS/s truth, node 13 plottable
if (truthPreview.length < 1000) fail(`/truth/preview: ${truthPreview.length} samples`);
if (!("node13_x" in truthPreview[0][1])) fail(`/truth/preview: no node13_x (${Object.keys(truthPreview[0][1])})`);

// /log against foxglove.Log
for (const [logTime, msg] of logs) checkLog("/log", logTime, msg);
if (logs.length < 2) fail(`/log: ${logs.length} messages`);
if (firstLog !== start) fail(`first log time ${firstLog} is not the run start ${start}`);
console.log(
  `foxglove interop: ${series.size} waveform channels, ${previewSamples} preview samples, ${truthPreview.length} truth preview samples, ${logs.length} log messages, from start_time_ns ${start} (${run.get("start_time")})`,
);

// the diagnosis sidecar: /diagnosis on the same timeline
if (diagnosisPath) {
  const d = await openMcap(diagnosisPath);
  const meta = await metadata(d, "diagnosis");
  if (meta?.get("start_time_ns") !== start.toString()) {
    fail(`diagnosis metadata start_time_ns ${meta?.get("start_time_ns")}, the log's is ${start}`);
  }
  const found = [];
  for await (const m of d.readMessages()) {
    const ch = d.channelsById.get(m.channelId);
    if (ch.topic !== "/diagnosis") fail(`sidecar topic ${ch.topic}`);
    const s = d.schemasById.get(ch.schemaId);
    if (s.name !== "foxglove.Log" || s.encoding !== "jsonschema" || ch.messageEncoding !== "json") {
      fail(`/diagnosis schema ${s.name} ${s.encoding} ${ch.messageEncoding}`);
    }
    const msg = JSON.parse(decoder.decode(m.data));
    checkLog("/diagnosis", m.logTime, msg);
    if (m.logTime < start || m.logTime > lastLog) {
      fail(`/diagnosis at ${m.logTime} ns, outside the log's ${start} .. ${lastLog}`);
    }
    found.push([m.logTime, msg]);
  }
  if (found.length === 0) fail("no /diagnosis message");
  const loose = found.find(([, m]) => m.message.startsWith("pedestal ") && m.message.includes("pedestal_looseness"));
  if (!loose) fail(`no pedestal looseness finding in ${found.map(([, m]) => m.message).join(" | ")}`);
  const [at, msg] = loose;
  if (msg.level !== 3 && msg.level !== 4) fail(`pedestal looseness at level ${msg.level}, not WARNING/ERROR`);
  for (const [, m] of found) console.log(`/diagnosis level ${m.level}: ${m.message}`);
  console.log(
    `foxglove diagnosis: ${found.length} messages, pedestal looseness at level ${msg.level}, ${Number(at - start) / 1e9} s after the start`,
  );
}
