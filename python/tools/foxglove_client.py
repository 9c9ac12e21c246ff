#!/usr/bin/env python3
"""A minimal Foxglove WebSocket client that checks a live rig's stream.

    "$(scripts/python-env.sh)" python/tools/foxglove_client.py --port 8765 \
        --topics /state /tension --messages 100 --timeout-s 10

Connects to ws://HOST:PORT offering the subprotocols foxglove.sdk.v1 (the Foxglove SDK's
server, which plant-proc --live runs) and foxglove.websocket.v1 (the older ws-protocol
servers; the same messages), waits for the server's
`advertise` of every named topic, subscribes to them, and receives binary message-data frames
(opcode 0x01, u32 subscription id, u64 log time, payload; little-endian) until each topic had
--messages of them (a topic may get more while it waits for the others). Each payload must be
JSON (the channel's encoding "json") with a `tick`. A refused connection (the rig still
starting) is tried again every 0.1 s until --timeout-s. Exits 0 with a one-line summary; 1 on
timeout, naming what was missing, or on a bad frame; 2 when it cannot connect.
"""

import argparse
import asyncio
import json
import struct
import sys
import time

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
OP_MESSAGE_DATA = 0x01
RETRY_S = 0.1  # between connection attempts while nobody listens on the port yet


class Failure(Exception):
    pass


async def run(host, port, topics, messages, timeout_s):
    from websockets.asyncio.client import connect

    wanted = list(dict.fromkeys(topics))
    channels = {}  # topic -> advertised channel
    subscriptions = {}  # subscription id -> topic
    counts = {t: 0 for t in wanted}
    first_tick, last_tick = {}, {}
    server_name = "?"
    deadline = time.monotonic() + timeout_s

    def missing():
        parts = []
        for t in wanted:
            if t not in channels:
                parts.append(f"{t}: never advertised")
            elif counts[t] < messages:
                parts.append(f"{t}: {counts[t]}/{messages} messages")
        return "; ".join(parts)

    uri = f"ws://{host}:{port}"
    while True:
        try:
            ws = await asyncio.wait_for(
                connect(uri, subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=None),
                timeout=max(deadline - time.monotonic(), 0.001),
            )
            break
        except ConnectionRefusedError as e:
            # The rig may still be starting: nobody listens yet. Try again until the deadline.
            if time.monotonic() + RETRY_S >= deadline:
                raise ConnectionError(f"cannot connect to {uri} within {timeout_s:g} s: {e!r}") from e
            await asyncio.sleep(RETRY_S)
        except (OSError, asyncio.TimeoutError) as e:
            raise ConnectionError(f"cannot connect to {uri}: {e!r}") from e
    async with ws:
        if ws.subprotocol not in SUBPROTOCOLS:
            raise Failure(f"{uri} answered subprotocol {ws.subprotocol!r}, none of {SUBPROTOCOLS}")
        next_id = 0
        while any(counts[t] < messages for t in wanted):
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(missing())
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=left)
            except asyncio.TimeoutError:
                raise TimeoutError(missing()) from None
            if isinstance(frame, str):
                msg = json.loads(frame)
                op = msg.get("op")
                if op == "serverInfo":
                    server_name = msg.get("name", "?")
                elif op == "advertise":
                    new = []
                    for ch in msg.get("channels", []):
                        t = ch.get("topic")
                        if t in counts and t not in channels:
                            channels[t] = ch
                            new.append({"id": next_id, "channelId": ch["id"]})
                            subscriptions[next_id] = t
                            next_id += 1
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                elif op == "unadvertise":
                    gone = set(msg.get("channelIds", []))
                    for t, ch in list(channels.items()):
                        if ch["id"] in gone and counts[t] < messages:
                            raise Failure(f"{t} was unadvertised after {counts[t]} messages")
                elif op == "status" and msg.get("level", 0) >= 2:
                    raise Failure(f"server error status: {msg.get('message')}")
                continue
            if len(frame) < 1 or frame[0] != OP_MESSAGE_DATA:
                continue  # time (0x02) and other binary ops
            if len(frame) < 13:
                raise Failure(f"message-data frame of {len(frame)} bytes (< 13)")
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = subscriptions.get(sub_id)
            if topic is None:
                raise Failure(f"message-data frame for unknown subscription {sub_id}")
            encoding = channels[topic].get("encoding")
            if encoding != "json":
                raise Failure(f"{topic}: channel encoding {encoding!r}, not 'json'")
            try:
                value = json.loads(frame[13:])
            except ValueError as e:
                raise Failure(f"{topic} message {counts[topic]}: payload not JSON ({e})") from None
            if not isinstance(value, dict) or not isinstance(value.get("tick"), int):
                raise Failure(f"{topic} message {counts[topic]} (log time {log_time}): no integer 'tick'")
            first_tick.setdefault(topic, value["tick"])
            last_tick[topic] = value["tick"]
            counts[topic] += 1
        if subscriptions:
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subscriptions)}))
    return server_name, counts, first_tick, last_tick


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--topics", nargs="+", default=["/state", "/tension"])
    ap.add_argument("--messages", type=int, default=100, help="N per topic")
    ap.add_argument("--timeout-s", type=float, default=10.0)
    args = ap.parse_args(argv)
    try:
        server, counts, first, last = asyncio.run(
            run(args.host, args.port, args.topics, args.messages, args.timeout_s)
        )
    except ConnectionError as e:
        print(f"foxglove_client: {e}", file=sys.stderr)
        return 2
    except TimeoutError as e:
        print(f"foxglove_client: timeout after {args.timeout_s:g} s: {e}", file=sys.stderr)
        return 1
    except Failure as e:
        print(f"foxglove_client: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # connection closed by the server, bad JSON text frame, ...
        print(f"foxglove_client: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    parts = ", ".join(f"{t} {counts[t]} (ticks {first[t]}..{last[t]})" for t in counts)
    print(f"foxglove_client: {server}: {parts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
