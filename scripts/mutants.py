#!/usr/bin/env python3
"""The boundary's mutation check: each mutant removes or weakens one validation rule of the
contract (docs/ipc.md, "What each field must be"); the tests of cdpr-rig and cdpr-model must
fail for every one. Run by scripts/mutants.sh in a clone of the repository (the files are
changed one at a time and restored). Prints a line per mutant and the figure."""
import subprocess, sys

muts = [
 ("shared/model/src/admission.rs", "s.tick <= l", "s.tick < l", "tick repeat allowed"),
 ("shared/model/src/admission.rs", "!close(s.t_s, expected_s, TIME_TOLERANCE * expected_s.max(h))", "!close(s.t_s, expected_s, 1e-3 * expected_s.max(h))", "t_s tolerance weakened x1e6"),
 ("shared/model/src/admission.rs", "!(-max..=max).contains(v)", "!(-100.0 * max..=100.0 * max).contains(v)", "speed bound x100"),
 ("shared/model/src/admission.rs", "!close(s.period_s, h, 1e-9 * h)", "!close(s.period_s, h, 10.0 * h)", "period tolerance x1e10"),
 ("shared/model/src/admission.rs", "let lo = Vec3::new(lo.x, lo.y, 0.0);", "let lo = Vec3::new(lo.x - 1.0, lo.y, 0.0);", "box widened"),
 ("shared/model/src/admission.rs", "let (lo, hi) = (MIN_CABLE_LENGTH_M, self.max_length_m);", "let (lo, hi) = (f64::NEG_INFINITY, self.max_length_m);", "no minimum length"),
 ("shared/model/src/admission.rs", "let (lo, hi) = (MIN_CABLE_LENGTH_M, self.max_length_m);", "let (lo, hi) = (MIN_CABLE_LENGTH_M, f64::INFINITY);", "no maximum length"),
 ("shared/rig/src/convert.rs", "    if unknown != 0 {\n        return Err", "    if unknown == u64::MAX {\n        return Err", "flags unchecked"),
 ("shared/rig/src/convert.rs", "stamped: in_order && (t.tick != k || t.state_sent_ns == k_sent_ns),", "stamped: in_order,", "echo unchecked"),
 ("shared/rig/src/convert.rs", "let in_order = t.state_sent_ns <= t.received_ns && t.received_ns <= t.sent_ns;", "let in_order = t.state_sent_ns <= t.received_ns;", "sent_ns order unchecked"),
 ("shared/model/src/safety.rs", "        } else if !t.stamped {\n            Some(Refusal::Stamps)\n", "", "stamps rule removed"),
 ("shared/model/src/safety.rs", "            .chain([&t.force_error_n])\n            .chain(p.iter().chain(v))\n", "", "force error and estimates finiteness removed"),
 ("shared/model/src/safety.rs", "        } else if t.force_error_n < 0.0 {\n            Some(Refusal::OutOfRange)\n", "", "negative force error allowed"),
 ("shared/model/src/safety.rs", "t.tensions_n.iter().any(|&v| v > self.max_n)", "t.tensions_n.iter().any(|&v| v > 10.0 * self.max_n)", "tension limit x10"),
 ("shared/model/src/safety.rs", "let refusal = if !t.ok {", "let refusal = if false {", "status unchecked"),
 ("shared/model/src/plant_side.rs", "} else if self.answered == Some(k) {", "} else if self.answered == Some(u64::MAX) {", "second answer allowed"),
 ("shared/model/src/controller_side.rs", "let checked = if version == 0 {", "let checked = if version == u64::MAX {", "gains version 0 allowed"),
 ("shared/model/src/controller_side.rs", "} else if version <= self.newest_version {", "} else if version < self.newest_version {", "gains repeat allowed"),
 ("shared/rig/src/convert.rs", "let n = usize::try_from(s.fault_count).ok().filter(|&n| n <= MAX_FAULTS)?;\n    let faults", "let n = usize::try_from(s.fault_count).ok().map(|n| n.min(MAX_FAULTS))?;\n    let faults", "fault count cut not refused"),
 ("shared/rig/src/convert.rs", "(DISTURBANCE_SINUSOID, true) =>", "(DISTURBANCE_SINUSOID, _) =>", "sinusoid finiteness unchecked"),
]

caught = 0
for f, a, b, name in muts:
    src = open(f).read()
    if a not in src:
        sys.exit(f"{f}: the code this mutant changes is gone, update scripts/mutants.py: {a!r}")
    open(f, "w").write(src.replace(a, b, 1))
    try:
        r = subprocess.run(
            "cargo nextest run -p cdpr-rig -p cdpr-model --no-fail-fast 2>&1",
            shell=True, capture_output=True, text=True, timeout=1800)
        out = r.stdout
    finally:
        open(f, "w").write(src)
    fails = sorted({l.split()[-1] for l in out.splitlines() if l.strip().startswith("FAIL [")})
    caught += bool(fails)
    print(("CAUGHT " if fails else "MISSED ") + name, fails[:3], flush=True)
print(f"{caught} of {len(muts)} mutants caught")
sys.exit(0 if caught == len(muts) else 1)
