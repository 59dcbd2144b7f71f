// Independent reader for `cstr-historian export --mcap` (ctest, via tests/integration/test_historian.cpp):
// @mcap/core, not our writer's code, reads the file and checks it against what the test counted in
// the database. Usage: node check_mcap.mjs FILE.mcap EXPECTED.json
//   EXPECTED = {"counts": {topic: n}, "seek": {"start_ns": "...", "end_ns": "...", "counts": {topic: n}}}
// (ns as decimal strings: they exceed JavaScript's exact integers). Exit 0 if all holds, 1 and
// every failed check on stderr otherwise.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open, readFile } from "node:fs/promises";

const [file, expectedFile] = process.argv.slice(2);
if (!file || !expectedFile) {
  console.error("usage: node check_mcap.mjs FILE.mcap EXPECTED.json");
  process.exit(2);
}
const expected = JSON.parse(await readFile(expectedFile, "utf8"));
const failures = [];
// Chunks are zstd-compressed when the historian was built with libzstd-dev (fzstd: pure JS).
const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };
const check = (ok, what) => { if (!ok) failures.push(what); };
const countsEqual = (got, want, what) => {
  for (const topic of new Set([...Object.keys(got), ...Object.keys(want)]))
    check((got[topic] ?? 0) === (want[topic] ?? 0), `${what}: ${topic} has ${got[topic] ?? 0} messages, expected ${want[topic] ?? 0}`);
};

// A stream read first: every record of the file in order, and each chunk's CRC checked.
{
  const stream = new McapStreamReader({ validateCrcs: true, decompressHandlers });
  stream.append(new Uint8Array(await readFile(file)));
  const channels = new Map();
  const counts = {};
  let footer = false;
  for (let r; (r = stream.nextRecord()); ) {
    if (r.type === "Channel") channels.set(r.id, r.topic);
    if (r.type === "Message") counts[channels.get(r.channelId)] = (counts[channels.get(r.channelId)] ?? 0) + 1;
    if (r.type === "Footer") footer = true;
  }
  check(footer && stream.done(), "stream read: the file does not end with a footer and the magic");
  countsEqual(counts, expected.counts, "stream read");
}

// The indexed reader: summary, chunk indexes and message indexes, as a viewer seeks.
const handle = await open(file, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });

const topicOf = new Map([...reader.channelsById].map(([id, c]) => [id, c.topic]));
const required = new Map();
for (const [id, c] of reader.channelsById) {
  check(c.messageEncoding === "json", `channel ${c.topic}: message encoding ${c.messageEncoding}, expected json`);
  const s = reader.schemasById.get(c.schemaId);
  check(s !== undefined, `channel ${c.topic}: no schema ${c.schemaId}`);
  if (!s) continue;
  check(s.encoding === "jsonschema", `schema ${s.name}: encoding ${s.encoding}, expected jsonschema`);
  let schema = {};
  try { schema = JSON.parse(new TextDecoder().decode(s.data)); } catch (e) { check(false, `schema ${s.name}: not JSON: ${e}`); }
  check(schema.type === "object", `schema ${s.name}: type ${schema.type}, expected object`);
  const props = Object.keys(schema.properties ?? {});
  check(props.length > 1 && props.every((p) => (schema.required ?? []).includes(p)),
        `schema ${s.name}: not every property is required`);
  check(props.every((p) => schema.properties[p].type !== undefined), `schema ${s.name}: a property without a type`);
  required.set(id, schema);
}

const stats = reader.statistics;
check(stats !== undefined, "no statistics record in the summary");
check(reader.chunkIndexes.length > 0, "no chunk indexes in the summary");
const statCounts = {};
for (const [id, n] of stats?.channelMessageCounts ?? []) statCounts[topicOf.get(id)] = Number(n);
countsEqual(statCounts, expected.counts, "statistics");

// Every message: in log_time order, its JSON valid against the channel's schema's types.
const typeOk = (t, v) => (Array.isArray(t) ? t : [t]).some((x) =>
  x === "null" ? v === null : x === "integer" ? Number.isInteger(v) : x === "number" ? typeof v === "number" : typeof v === x);
const counts = {};
let last = -1n;
let badOrder = 0, badJson = 0;
for await (const m of reader.readMessages()) {
  const topic = topicOf.get(m.channelId);
  counts[topic] = (counts[topic] ?? 0) + 1;
  if (m.logTime < last) ++badOrder;
  last = m.logTime;
  const schema = required.get(m.channelId);
  try {
    const v = JSON.parse(new TextDecoder().decode(m.data));
    if (!schema.required.every((k) => k in v && typeOk(schema.properties[k].type, v[k]))) ++badJson;
  } catch { ++badJson; }
}
countsEqual(counts, expected.counts, "indexed read");
check(badOrder === 0, `indexed read: ${badOrder} messages out of log_time order`);
check(badJson === 0, `indexed read: ${badJson} messages not valid against their schema`);

// Seeking by time: only messages within [start, end], as many as the database has there.
const start = BigInt(expected.seek.start_ns), end = BigInt(expected.seek.end_ns);
const seek = {};
let outside = 0;
for await (const m of reader.readMessages({ startTime: start, endTime: end })) {
  const topic = topicOf.get(m.channelId);
  seek[topic] = (seek[topic] ?? 0) + 1;
  if (m.logTime < start || m.logTime > end) ++outside;
}
check(outside === 0, `seek: ${outside} messages outside [${start}, ${end}]`);
countsEqual(seek, expected.seek.counts, "seek");
await handle.close();

const total = Object.values(counts).reduce((a, b) => a + b, 0);
if (failures.length) {
  for (const f of failures) console.error("FAIL " + f);
  process.exit(1);
}
console.log(`mcap ok: ${total} messages on ${reader.channelsById.size} channels in ${reader.chunkIndexes.length} chunks ` +
            `(compression "${reader.chunkIndexes[0]?.compression ?? ""}"); ` +
            `seek [${start}, ${end}] gave ${Object.values(seek).reduce((a, b) => a + b, 0)}`);
