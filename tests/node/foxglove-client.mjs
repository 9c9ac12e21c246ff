#!/usr/bin/env node
// Foxglove's own npm client (@foxglove/ws-protocol's FoxgloveClient, over the `ws` package)
// pointed at a live rig, as the viewers built on that library connect (Lichtblick among them):
//
//   node tests/node/foxglove-client.mjs --port 8765 --topics /state /tension --messages 500 --timeout-s 30
//
// It offers only the subprotocol the library names, FoxgloveClient.SUPPORTED_SUBPROTOCOL
// ("foxglove.websocket.v1"), waits for the server's advertisement of every named topic,
// subscribes, and counts message-data frames until each topic had --messages of them. Every
// payload must be JSON with a numeric `tick`. A refused connection (the rig still starting) is
// tried again every 0.1 s until --timeout-s. Exits 0 with a one-line summary
// ("/state N (ticks a..b), /tension M (ticks c..d)"), 1 on a timeout naming what was missing or
// on a bad message, 2 on bad arguments.
import wsProtocol from "@foxglove/ws-protocol"; // a CommonJS package: its default export
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

function parseArgs(argv) {
  const args = { host: "127.0.0.1", port: null, topics: [], messages: 100, timeoutS: 10 };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === "--host") args.host = argv[++i];
    else if (a === "--port") args.port = Number(argv[++i]);
    else if (a === "--messages") args.messages = Number(argv[++i]);
    else if (a === "--timeout-s") args.timeoutS = Number(argv[++i]);
    else if (a === "--topics") {
      while (i + 1 < argv.length && !argv[i + 1].startsWith("--")) args.topics.push(argv[++i]);
    } else throw new Error(`unknown argument ${a}`);
  }
  if (!Number.isInteger(args.port) || args.port <= 0) throw new Error("--port PORT is required");
  if (args.topics.length === 0) throw new Error("--topics needs at least one topic");
  if (!(args.messages > 0) || !(args.timeoutS > 0)) throw new Error("--messages and --timeout-s must be positive");
  return args;
}

function fail(code, message) {
  console.error(`foxglove-client.mjs: ${message}`);
  process.exit(code);
}

let args;
try {
  args = parseArgs(process.argv.slice(2));
} catch (e) {
  fail(2, e.message);
}

const url = `ws://${args.host}:${args.port}`;
const deadline = Date.now() + args.timeoutS * 1000;
const counts = new Map(args.topics.map((t) => [t, 0]));
const ticks = new Map();
const subscriptions = new Map(); // subscription id -> topic
const decoder = new TextDecoder();
let lastError = "no connection yet";

setTimeout(() => {
  const missing = [...counts].filter(([, n]) => n < args.messages).map(([t, n]) => `${t} ${n} of ${args.messages}`);
  fail(1, `timeout after ${args.timeoutS} s on ${url}: ${missing.join(", ") || "?"}; last: ${lastError}`);
}, Math.max(0, deadline - Date.now())).unref();

function connect() {
  const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  let opened = false;
  client.on("open", () => {
    opened = true;
    if (ws.protocol !== FoxgloveClient.SUPPORTED_SUBPROTOCOL) {
      fail(1, `${url} answered subprotocol '${ws.protocol}', not '${FoxgloveClient.SUPPORTED_SUBPROTOCOL}'`);
    }
  });
  client.on("error", (e) => {
    lastError = String(e?.message ?? e);
  });
  client.on("close", () => {
    if (!opened && Date.now() < deadline) setTimeout(connect, 100);
    else if (opened && !done()) fail(1, `${url} closed the connection before every topic had its messages`);
  });
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      if (counts.has(ch.topic) && ![...subscriptions.values()].includes(ch.topic)) {
        if (ch.encoding !== "json") fail(1, `${ch.topic} is advertised with encoding '${ch.encoding}', not json`);
        subscriptions.set(client.subscribe(ch.id), ch.topic);
      }
    }
  });
  client.on("message", ({ subscriptionId, data }) => {
    const topic = subscriptions.get(subscriptionId);
    if (topic === undefined) return;
    let payload;
    try {
      payload = JSON.parse(decoder.decode(data));
    } catch (e) {
      fail(1, `${topic}: a payload that is not JSON: ${e.message}`);
    }
    if (typeof payload.tick !== "number") fail(1, `${topic}: a message without a numeric tick`);
    counts.set(topic, counts.get(topic) + 1);
    const [lo, hi] = ticks.get(topic) ?? [payload.tick, payload.tick];
    ticks.set(topic, [Math.min(lo, payload.tick), Math.max(hi, payload.tick)]);
    if (done()) {
      const parts = args.topics.map((t) => `${t} ${counts.get(t)} (ticks ${ticks.get(t)[0]}..${ticks.get(t)[1]})`);
      console.log(`foxglove-client.mjs: ${url} (${ws.protocol}): ${parts.join(", ")}`);
      client.close();
      process.exit(0);
    }
  });
}

function done() {
  return [...counts.values()].every((n) => n >= args.messages);
}

connect();
