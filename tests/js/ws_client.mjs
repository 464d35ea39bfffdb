// A real Foxglove WebSocket client for the bridge tests: Foxglove's own libraries, no project code.
//
//   node tests/js/ws_client.mjs ws://127.0.0.1:8765 SECONDS [UNTIL_TOPICS]
//
// Connects with FoxgloveClient (@foxglove/ws-protocol) over `ws`, subprotocol foxglove.sdk.v1,
// subscribes to every advertised channel (also those advertised later), decodes CDR messages with
// their ros2msg schema (@foxglove/rosmsg + @foxglove/rosmsg2-serialization) and JSON messages
// with JSON.parse, asks for all parameters and the connection graph (where the server has
// those capabilities), and after SECONDS prints one JSON object on stdout (with UNTIL_TOPICS, a
// comma-separated list of topics, as soon as each of those has had a message, after at least
// 2 s, so that a loaded machine gets up to SECONDS for it):
//   {serverInfo, channels: {topic: {encoding, schemaName, schemaEncoding}},
//    received: {topic: n}, decoded: {topic: n}, errors: {topic: "first error"},
//    samples: {topic: {field: value}}, time: {count, last}, services: [...],
//    parameters: {count, names}, graph: {publishedTopics: {topic: [node]},
//    advertisedServices: {service: [node]}}}
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = rosmsg2;

const [url, secondsArg, untilArg] = process.argv.slice(2);
if (!url) {
  console.error("usage: node ws_client.mjs ws://HOST:PORT [SECONDS [UNTIL_TOPICS]]");
  process.exit(2);
}
const seconds = Number(secondsArg ?? "5");
const untilTopics = untilArg === undefined ? null : untilArg.split(",").filter(Boolean);
const started = Date.now();
const SUBPROTOCOL = "foxglove.sdk.v1"; // FoxgloveClient.SUPPORTED_SUBPROTOCOL is the older v1 name

const out = {
  serverInfo: null,
  channels: {},
  received: {},
  decoded: {},
  errors: {},
  samples: {},
  time: { count: 0, last: null },
  services: [],
  parameters: null,
  graph: null,
};
const bySubscription = new Map(); // subscription id -> {topic, decode}

function decoderFor(channel) {
  if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    return (data) => reader.readMessage(data);
  }
  if (channel.encoding === "json") {
    const text = new TextDecoder();
    return (data) => JSON.parse(text.decode(data));
  }
  return null; // e.g. protobuf: counted, not decoded here
}

function summary(msg) {
  // a few scalar fields of a decoded message, so a test can check values
  const keep = {};
  for (const [key, value] of Object.entries(msg ?? {})) {
    if (["number", "string", "boolean"].includes(typeof value)) {
      keep[key] = typeof value === "string" ? value.slice(0, 80) : value;
    } else if (typeof value === "bigint") {
      keep[key] = Number(value);
    } else if (value && typeof value === "object" && "sec" in value && "nanosec" in value) {
      keep[key] = value; // a builtin_interfaces/Time
    } else if (value && typeof value === "object" && "stamp" in value) {
      keep[`${key}.stamp`] = value.stamp; // a std_msgs/Header
      keep[`${key}.frame_id`] = value.frame_id;
    } else if (value && typeof value.length === "number") {
      keep[`${key}.length`] = value.length;
    }
  }
  return keep;
}

const ws = new WebSocket(url, [SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
let done = false;

function finish(code) {
  if (done) return;
  done = true;
  process.stdout.write(JSON.stringify(out) + "\n");
  try {
    client.close();
  } catch {
    // already closed
  }
  process.exit(code);
}

client.on("error", (err) => {
  out.errors["<connection>"] = String(err?.message ?? err);
  finish(1);
});
client.on("close", () => finish(out.serverInfo ? 0 : 1));
client.on("serverInfo", (info) => {
  out.serverInfo = { name: info.name, capabilities: info.capabilities };
  if (info.capabilities.includes("parameters")) {
    client.getParameters([], "all");
  }
  if (info.capabilities.includes("connectionGraph")) {
    client.subscribeConnectionGraph();
  }
});
client.on("connectionGraphUpdate", (event) => {
  out.graph ??= { publishedTopics: {}, advertisedServices: {} };
  for (const t of event.publishedTopics) out.graph.publishedTopics[t.name] = t.publisherIds;
  for (const s of event.advertisedServices) out.graph.advertisedServices[s.name] = s.providerIds;
});
client.on("parameterValues", (event) => {
  out.parameters = { count: event.parameters.length, names: event.parameters.map((p) => p.name) };
});
client.on("time", (event) => {
  out.time.count += 1;
  out.time.last = Number(event.timestamp);
});
client.on("advertiseServices", (services) => {
  for (const service of services) out.services.push(service.name);
});
client.on("advertise", (channels) => {
  for (const channel of channels) {
    out.channels[channel.topic] = {
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding ?? null,
    };
    out.received[channel.topic] ??= 0;
    out.decoded[channel.topic] ??= 0;
    let decode = null;
    try {
      decode = decoderFor(channel);
    } catch (err) {
      out.errors[channel.topic] = `schema: ${err.message}`;
    }
    const id = client.subscribe(channel.id);
    bySubscription.set(id, { topic: channel.topic, decode });
  }
});
client.on("message", (event) => {
  const sub = bySubscription.get(event.subscriptionId);
  if (!sub) return;
  out.received[sub.topic] += 1;
  if (!sub.decode) return;
  try {
    const msg = sub.decode(event.data);
    out.decoded[sub.topic] += 1;
    out.samples[sub.topic] ??= summary(msg);
  } catch (err) {
    out.errors[sub.topic] ??= `decode: ${err.message}`;
  }
});

setTimeout(() => finish(0), seconds * 1000);
if (untilTopics !== null) {
  setInterval(() => {
    if (Date.now() - started >= 2000 && untilTopics.every((t) => (out.received[t] ?? 0) > 0)) {
      finish(0);
    }
  }, 200);
}
