#!/usr/bin/env python3
"""Checks a rig recording (MCAP): every per-tick topic has ticks exactly 0..N-1, once each, in
order.

    "$(scripts/python-env.sh)" python/tools/check_mcap.py runs/x/run.mcap --ticks 3000

For each topic (default: /state /tension /latency /safety /controller_input) every message
must be on a channel with message encoding "json" and a schema of encoding "jsonschema", and
decode as a JSON object whose integer `tick` fields run 0, 1, ..., N-1 in the file's order with
non-decreasing log times. Prints {topic: count} as JSON on stdout; exits 0 when all is right,
1 naming the first problem (stderr), 2 when the file cannot be read.
"""

import argparse
import json
import sys

DEFAULT_TOPICS = ["/state", "/tension", "/latency", "/safety", "/controller_input"]


def check(path, ticks, topics):
    """({topic: count}, first problem or None)."""
    from mcap.reader import make_reader

    counts = {t: 0 for t in topics}
    last_log_time = {}
    problem = None
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
            topic = channel.topic
            k = counts[topic]
            where = f"{topic} message {k} (log time {message.log_time})"
            if problem is None:
                if channel.message_encoding != "json":
                    problem = f"{where}: message encoding {channel.message_encoding!r}, not 'json'"
                elif schema is None or schema.encoding != "jsonschema":
                    enc = None if schema is None else schema.encoding
                    problem = f"{where}: schema encoding {enc!r}, not 'jsonschema'"
                else:
                    try:
                        value = json.loads(message.data)
                    except (ValueError, UnicodeDecodeError) as e:
                        value, problem = None, f"{where}: not JSON ({e})"
                    if problem is None:
                        tick = value.get("tick") if isinstance(value, dict) else None
                        if not isinstance(value, dict):
                            problem = f"{where}: not a JSON object"
                        elif "tick" not in value:
                            problem = f"{where}: no 'tick' field"
                        elif not isinstance(tick, int) or isinstance(tick, bool):
                            problem = f"{where}: tick {tick!r} is not an integer"
                        elif tick != k:
                            problem = f"{where}: tick {tick}, expected {k}"
                        elif k >= ticks:
                            problem = f"{where}: tick {tick} beyond --ticks {ticks}"
                        elif message.log_time < last_log_time.get(topic, 0):
                            problem = (
                                f"{where}: log time goes back from {last_log_time[topic]}"
                            )
            last_log_time[topic] = message.log_time
            counts[topic] = k + 1
    if problem is None:
        for topic in topics:
            if counts[topic] != ticks:
                problem = f"{topic}: {counts[topic]} messages, expected ticks 0..{ticks - 1}"
                break
    return counts, problem


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file", help="the MCAP file")
    ap.add_argument("--ticks", type=int, required=True, help="N: ticks 0..N-1 expected")
    ap.add_argument("--topics", nargs="+", default=DEFAULT_TOPICS, help="per-tick topics")
    args = ap.parse_args(argv)
    try:
        counts, problem = check(args.file, args.ticks, args.topics)
    except Exception as e:  # unreadable or corrupt file
        print(f"check_mcap: cannot read {args.file}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    print(json.dumps(counts))
    if problem:
        print(f"check_mcap: {args.file}: {problem}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
