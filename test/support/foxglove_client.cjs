// Foxglove's published client (@foxglove/ws-protocol) against a server: prints one JSON line with the
// negotiated subprotocol and the advertised channels, subscribes to the topic given, then prints one
// line per message (the decoded JSON payload) until COUNT messages came; exit 1 on an error or close.
// usage: node foxglove_client.cjs ws://127.0.0.1:PORT TOPIC COUNT
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, topic, count] = process.argv.slice(2);
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
ws.on("unexpected-response", (_req, res) => { console.log(JSON.stringify({ httpStatus: res.statusCode })); process.exit(1); });
const client = new FoxgloveClient({ ws });
let subscription = null, got = 0;
client.on("serverInfo", info => console.log(JSON.stringify({ serverInfo: info.name })));
client.on("advertise", channels => {
  console.log(JSON.stringify({ protocol: ws.protocol, channels: channels.map(c => ({ topic: c.topic, encoding: c.encoding, schemaEncoding: c.schemaEncoding })) }));
  const mine = channels.find(c => c.topic === topic);
  if (mine && subscription === null) {
    subscription = client.subscribe(mine.id);
    console.log(JSON.stringify({ subscribed: topic }));
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const text = new TextDecoder().decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  console.log(JSON.stringify({ subscriptionId, ours: subscriptionId === subscription, message: JSON.parse(text) }));
  if (++got >= Number(count)) { client.close(); process.exit(0); }
});
client.on("error", e => { console.log(JSON.stringify({ error: String(e && e.message || e) })); process.exit(1); });
client.on("close", () => { console.log(JSON.stringify({ closed: true })); process.exit(1); });
