#!/usr/bin/env python3
"""Watches a running rig: subscribes to its state and tension topics (subscribers only: it
never opens a publisher or notifier on them, so it can never command) and prints one line
per --every ticks.

    "$(scripts/python-env.sh)" python/examples/observer.py --rig demo --every 100

--count N exits 0 once at least N states and N tensions were received; --timeout-s exits
non-zero when that (or, without --count, the end of the run) did not come in time. A state
with STATE_END ends it too (0 if --count was met or not asked for).
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from cdpr_ipc import STATE_END, IpcError, Observer  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", default="default", help="rig name (services cdpr/<rig>/...)")
    ap.add_argument("--every", type=int, default=100, help="print a line every N ticks (0: never)")
    ap.add_argument("--count", type=int, default=0, help="exit 0 after N states and N tensions")
    ap.add_argument("--timeout-s", type=float, default=60.0, help="give up after this long")
    ap.add_argument("--poll-s", type=float, default=1e-3, help="poll interval")
    args = ap.parse_args(argv)

    try:
        obs = Observer(args.rig, node_name="py-observer")
    except IpcError as e:
        print(f"observer: {e}", file=sys.stderr)
        return 2
    n_states = n_tensions = 0
    tensions = {}  # tick -> tensions, until the line for that tick is printed
    pending = []  # states whose line waits for its tension
    give_up = time.monotonic() + args.timeout_s
    ended = None
    try:
        while True:
            for s in obs.states():
                if s.flags & STATE_END:
                    ended = s
                    continue
                n_states += 1
                if args.every and s.tick % args.every == 0:
                    pending.append(s)
            for t in obs.tensions():
                n_tensions += 1
                if args.every and t.tick % args.every == 0:
                    tensions[t.tick] = list(t.tensions_n)
            while pending and (pending[0].tick in tensions or ended is not None):
                s = pending.pop(0)
                p = s.position_m
                ts = tensions.pop(s.tick, None)
                shown = "-" if ts is None else "[" + ", ".join(f"{x:.2f}" for x in ts) + "]"
                print(f"tick {s.tick} p=({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m T={shown} N", flush=True)
            if args.count and n_states >= args.count and n_tensions >= args.count:
                print(f"observer: {n_states} states, {n_tensions} tensions on rig {args.rig!r}")
                return 0
            if ended is not None:
                print(
                    f"observer: the run ended at tick {ended.tick}; {n_states} states, "
                    f"{n_tensions} tensions on rig {args.rig!r}"
                )
                if args.count:
                    print(f"observer: fewer than --count {args.count} of each", file=sys.stderr)
                    return 1
                return 0
            if obs.stop_requested():
                print("observer: the rig was asked to stop", file=sys.stderr)
                return 1
            if time.monotonic() > give_up:
                want = f" (wanted {args.count} of each)" if args.count else ""
                print(
                    f"observer: timeout after {args.timeout_s:g} s on rig {args.rig!r}: "
                    f"{n_states} states, {n_tensions} tensions{want}",
                    file=sys.stderr,
                )
                return 1
            time.sleep(args.poll_s)
    except KeyboardInterrupt:
        return 130
    finally:
        obs.close()


if __name__ == "__main__":
    sys.exit(main())
