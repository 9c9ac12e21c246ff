#!/usr/bin/env python3
"""A plant side as a bridge author would start one: a point mass on four cables, in lockstep
with a controller, over the rig's IPC contract (docs/ipc.md).

    target/release/controller-proc --rig demo &
    "$(scripts/python-env.sh)" python/examples/plant_side.py --rig demo --ticks 3000

Each tick k: send StateSample k, notify, wait for the TensionSample answering k, check it
(tick and state_sent_ns echoed, status OK, tensions finite and within the limits, force
finite), apply it for [k h, (k+1) h], step (semi-implicit Euler). Then the STATE_END sample,
which ends the controller. Exit 0 only if every answer passed its checks; 1 on failed checks,
2 on a timeout or IPC error, 130 on Ctrl-C (after asking the rig to stop).
"""

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from cdpr_ipc import STATE_END, TENSION_OK, IpcError, PlantSide, StateSample  # noqa: E402

ANCHORS = ((0.0, 0.0, 3.0), (4.0, 0.0, 3.0), (4.0, 4.0, 3.0), (0.0, 4.0, 3.0))
MASS_KG = 5.0
GRAVITY = (0.0, 0.0, -9.81)
START = (2.6, 2.0, 1.5)
PERIOD_S = 1e-3
TOLERANCE = 1e-9


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def norm(a):
    return math.sqrt(sum(x * x for x in a))


def cables(p, v):
    """Cable lengths |A_i - p| and their rates d/dt = -u_i . v (u_i: unit vector to A_i)."""
    lengths, rates, units = [], [], []
    for a in ANCHORS:
        d = sub(a, p)
        n = norm(d)
        u = tuple(x / n for x in d)
        lengths.append(n)
        rates.append(-sum(ui * vi for ui, vi in zip(u, v)))
        units.append(u)
    return lengths, rates, units


def check(t, k, sent_ns, lo, hi):
    """The problems of tension sample ``t`` as the answer to tick ``k`` (empty: it passed)."""
    problems = []
    if t.tick != k:
        problems.append(f"tick echo {t.tick}")
    if t.state_sent_ns != sent_ns:
        problems.append(f"state_sent_ns echo {t.state_sent_ns} != {sent_ns}")
    if t.status != TENSION_OK:
        problems.append(f"status {t.status}")
    tensions = list(t.tensions_n)
    if not all(math.isfinite(x) for x in tensions):
        problems.append(f"non-finite tensions {tensions}")
    else:
        out = [x for x in tensions if not (lo - TOLERANCE <= x <= hi + TOLERANCE)]
        if out:
            problems.append(f"tensions {tensions} outside [{lo:g}, {hi:g}] N")
    if not all(math.isfinite(x) for x in t.force_n):
        problems.append(f"non-finite force_n {list(t.force_n)}")
    return problems


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", default="default", help="rig name (services cdpr/<rig>/...)")
    ap.add_argument("--ticks", type=int, default=3000, help="ticks to run (N)")
    ap.add_argument("--timeout-s", type=float, default=5.0, help="wait for each tick's answer")
    ap.add_argument("--startup-timeout-s", type=float, default=10.0, help="wait for a controller")
    ap.add_argument("--tension-min", type=float, default=1.0, help="N")
    ap.add_argument("--tension-max", type=float, default=150.0, help="N")
    ap.add_argument("--every", type=int, default=0, help="print a progress line every N ticks")
    args = ap.parse_args(argv)
    h = PERIOD_S

    try:
        side = PlantSide(args.rig, node_name="py-plant")
        side.wait_for_controller(args.startup_timeout_s)
    except (IpcError, TimeoutError, InterruptedError) as e:
        print(f"plant_side: {e}", file=sys.stderr)
        return 2

    p, v = START, (0.0, 0.0, 0.0)
    applied = (0.0, 0.0, 0.0, 0.0)  # the last good tensions (held when an answer is refused)
    answered = failed = 0
    max_dev = max_est_err = 0.0
    first_problems = []
    k = 0

    def end(tick):
        s = StateSample(tick=tick, sent_ns=time.monotonic_ns(), flags=STATE_END, t_s=tick * h, period_s=h)
        s.position_m[:] = p
        s.velocity_m_s[:] = v
        side.send_state(s)

    try:
        t0 = time.monotonic_ns()
        for k in range(args.ticks):
            if k % 100 == 0 and side.stop_line.requested():
                print(f"plant_side: the rig was asked to stop at tick {k}", file=sys.stderr)
                return 2
            lengths, rates, units = cables(p, v)
            s = StateSample(tick=k, scheduled_ns=time.monotonic_ns(), t_s=k * h, period_s=h)
            s.position_m[:] = p
            s.velocity_m_s[:] = v
            s.cable_lengths_m[:] = lengths
            s.cable_rates_m_s[:] = rates
            s.sent_ns = time.monotonic_ns()
            side.send_state(s)
            t = side.wait_for_tension(k, args.timeout_s)
            if t is None:
                late = ", ".join(f"tick {d.tick}" for d in side.discarded) or "none"
                print(
                    f"plant_side: no tension for tick {k} within {args.timeout_s:g} s "
                    f"on cdpr/{args.rig}/tension (other answers seen: {late})",
                    file=sys.stderr,
                )
                end(k)
                return 2
            answered += 1
            problems = check(t, k, s.sent_ns, args.tension_min, args.tension_max)
            if problems:
                failed += 1
                if len(first_problems) < 5:
                    first_problems.append(f"tick {k}: " + "; ".join(problems))
                    print(f"plant_side: check failed at tick {k}: {'; '.join(problems)}", file=sys.stderr)
            if t.status == TENSION_OK and all(math.isfinite(x) for x in t.tensions_n):
                applied = tuple(t.tensions_n)
                max_est_err = max(max_est_err, norm(sub(tuple(t.estimated_position_m), p)))
            # Semi-implicit Euler: a from the tensions at p, v first, then p with the new v.
            force = [MASS_KG * g for g in GRAVITY]
            for ti, u in zip(applied, units):
                for j in range(3):
                    force[j] += ti * u[j]
            v = tuple(vj + h * fj / MASS_KG for vj, fj in zip(v, force))
            p = tuple(pj + h * vj for pj, vj in zip(p, v))
            max_dev = max(max_dev, norm(sub(p, START)))
            if args.every and (k + 1) % args.every == 0:
                print(f"tick {k} p=({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) T={[round(x, 2) for x in applied]}")
        end(args.ticks)
        wall_s = (time.monotonic_ns() - t0) / 1e9
    except KeyboardInterrupt:
        side.request_stop()
        print(f"plant_side: interrupted at tick {k}; asked the rig to stop", file=sys.stderr)
        return 130
    except IpcError as e:
        print(f"plant_side: {e}", file=sys.stderr)
        return 2
    finally:
        side.close()

    print(
        f"plant_side: {answered}/{args.ticks} ticks answered, {failed} failed checks, "
        f"max deviation from start {max_dev:.4f} m, final position "
        f"({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m, max |estimate - truth| {max_est_err:.2e} m, "
        f"{wall_s:.2f} s"
    )
    if failed:
        print(f"plant_side: FAILED: {failed} answers failed their checks, first: {first_problems[0]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
