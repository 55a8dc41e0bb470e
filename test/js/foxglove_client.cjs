// The official Foxglove WebSocket client (@foxglove/ws-protocol) on a running clot_ros rig.
//
// node foxglove_client.cjs URL SECONDS OUT.json TOPIC...
//
// Subscribes to TOPIC..., decodes each message with @foxglove/rosmsg2-serialization from the
// channel's advertised ros2msg schema, for SECONDS; then sends what a careless client sends
// (garbage, a subscription to an unknown channel, an out-of-range and a good flow command) and
// drops the connection without a close handshake while still subscribed. Writes what it
// decoded to OUT.json (nanosecond times as strings). Resolved through NODE_PATH (the test's
// cache folder of pinned packages).
'use strict';

const fs = require('fs');
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const WebSocket = require('ws');

const [url, seconds, outPath, ...topics] = process.argv.slice(2);
const ns = (t) => (BigInt(t.sec) * 1000000000n + BigInt(t.nanosec)).toString();
const summaries = {
  '/clock': (m) => ({ stamp_ns: ns(m.clock) }),
  '/robot/pose': (m) => ({
    stamp_ns: ns(m.header.stamp), frame_id: m.header.frame_id,
    position: [m.pose.position.x, m.pose.position.y, m.pose.position.z],
  }),
  '/camera/image_raw': (m) => ({
    stamp_ns: ns(m.header.stamp), width: m.width, height: m.height, encoding: m.encoding,
    bytes: m.data.length, checksum: m.data.reduce((a, b) => (a + b) % 4294967296, 0),
  }),
  '/clot/volume_mm3': (m) => ({ data: m.data }),
};

const out = { subprotocol: null, channels: {}, messages: {}, server_times: [], statuses: [] };
for (const topic of topics) out.messages[topic] = [];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL, 'foxglove.sdk.v1']);
const client = new FoxgloveClient({ ws });
const subscriptions = new Map(); // subscription id -> { topic, reader }

client.on('error', (err) => { console.error(`client error: ${err}`); });
client.on('open', () => { out.subprotocol = ws.protocol; });
client.on('serverInfo', (info) => { out.capabilities = info.capabilities; });
client.on('status', (status) => { out.statuses.push(status); });
client.on('time', ({ timestamp }) => { out.server_times.push(timestamp.toString()); });
client.on('advertise', (channels) => {
  for (const channel of channels) {
    if (!topics.includes(channel.topic) || out.channels[channel.topic]) continue;
    out.channels[channel.topic] = {
      schemaName: channel.schemaName, schemaEncoding: channel.schemaEncoding,
      encoding: channel.encoding,
    };
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    subscriptions.set(client.subscribe(channel.id), { topic: channel.topic, reader });
  }
});
client.on('message', ({ subscriptionId, timestamp, data }) => {
  const sub = subscriptions.get(subscriptionId);
  if (!sub) return;
  const message = sub.reader.readMessage(data);
  out.messages[sub.topic].push({ log_ns: timestamp.toString(), ...summaries[sub.topic](message) });
});

const misbehave = () => {
  ws.send('garbage');
  ws.send(JSON.stringify({ op: 'subscribe', subscriptions: [{ id: 9999, channelId: 987654 }] }));
  const flow = client.advertise({
    topic: '/pump/cmd_flow_rate_ml_per_h', encoding: 'json', schemaName: 'std_msgs/msg/Float64',
  });
  client.sendMessage(flow, new TextEncoder().encode('{"data": 1e9}'));
  client.sendMessage(flow, new TextEncoder().encode('{"data": 12.5}'));
};

setTimeout(() => {
  misbehave();
  setTimeout(() => {
    fs.writeFileSync(outPath, JSON.stringify(out));
    ws.terminate(); // mid-stream, subscribed, no close handshake
    process.exit(0);
  }, 1000);
}, Number(seconds) * 1000);
