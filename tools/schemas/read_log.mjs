// Reads an invigorate episode log with the TypeScript MCAP library (npm @mcap/core, through its
// index and summary), a reader independent of the Rust writer and of PyPI's mcap: every channel's
// schema and message count, each protobuf message (Foxglove's schemas) decoded by protobufjs from
// the FileDescriptorSet the log carries, each JSON message parsed.
//
//   (cd tools/schemas && npm install --no-save @mcap/core@2.2.2 @mcap/nodejs@1.0.2 protobufjs@7)
//   node tools/schemas/read_log.mjs out/demo/episode.mcap
//
// Exits 1 on a log the library refuses or a message that does not decode, naming its channel.
import { open } from "node:fs/promises";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

const path = process.argv[2];
const handle = await open(path, "r");
const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle) });
const decoders = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  if (schema.encoding === "protobuf") {
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
    const type = root.lookupType(schema.name);
    decoders.set(id, (data) => type.toObject(type.decode(data)));
  } else if (schema.encoding === "jsonschema") {
    decoders.set(id, (data) => JSON.parse(new TextDecoder().decode(data)));
  } else {
    console.error(`${channel.topic}: unexpected schema encoding ${schema.encoding}`);
    process.exit(1);
  }
}
const counts = new Map();
for await (const m of reader.readMessages()) {
  const channel = reader.channelsById.get(m.channelId);
  try {
    decoders.get(m.channelId)(m.data);
  } catch (e) {
    console.error(`${channel.topic} message ${m.sequence}: does not decode: ${e.message}`);
    process.exit(1);
  }
  counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
}
await handle.close();
const rows = [...reader.channelsById].map(([id, c]) => {
  const s = reader.schemasById.get(c.schemaId);
  return `${c.topic}: ${counts.get(id) ?? 0} messages decoded as ${s.name} (${s.encoding})`;
});
for (const r of rows.sort()) console.log(r);
