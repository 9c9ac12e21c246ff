//! The boundary's rules, tested against docs/ipc.md and against runs: every field of every
//! sample has a row in the doc's rules table, and the values that table says are refused (or
//! not read) are sent through the code that decides (`controller::answer`, the plant side's
//! `receive`, the definitions' decoding, `offer_gains`). Then stateful properties: runs with
//! bad samples at random places answer every valid sample exactly as the same run with the bad
//! samples lost; and the mutation check: with any single state rule switched off, the suite's
//! cases catch it.

use crate::controller::answer;
use crate::convert;
use crate::plant::Simulation;
use cdpr_ipc::samples::{
    DISTURBANCE_SINUSOID, DisturbanceSample, GainsSample, STATE_BRAKED, StateSample, TENSION_NO_COMMAND, TENSION_OK,
    TensionSample,
};
use cdpr_model::admission::{RULES, StateRules};
use cdpr_model::controller_side::ControllerSide;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::Schedule;
use cdpr_model::gains::Gains;
use cdpr_model::plant_side::{PlantSide, Receipt, TickInputs};
use cdpr_model::realism::Sensing;
use cdpr_model::safety::SafetySettings;
use cdpr_model::scenario::Scenario;
use cdpr_model::tick::StateInput;
use cdpr_model::{Vec3, Vec4};
use proptest::prelude::*;

/// The two ways a controller reads the plant: the true state, or the encoders.
fn scenario(encoders: bool) -> Scenario {
    let s = cdpr_config::load_scenario(None, None).expect("the default scenario");
    assert!(
        matches!(s.realism.sensing, Sensing::Encoders { .. }),
        "the default reads encoders"
    );
    if encoders {
        s
    } else {
        let mut truth = s;
        truth.realism.sensing = Sensing::Truth;
        truth
    }
}

/// A state sample as plant-proc publishes it.
fn sample(s: &StateInput, lengths_m: Vec4, sent_ns: u64) -> StateSample {
    StateSample {
        tick: s.tick,
        scheduled_ns: sent_ns.saturating_sub(5),
        sent_ns,
        flags: if s.braked { STATE_BRAKED } else { 0 },
        t_s: s.t_s,
        period_s: s.period_s,
        position_m: s.position_m.into(),
        velocity_m_s: s.velocity_m_s.into(),
        cable_lengths_m: lengths_m.into(),
        cable_rates_m_s: [0.0; 4],
    }
}

/// The two sides of `s`, the plant guarded as plant-proc's and publishing its lengths.
fn closed_loop(s: &Scenario) -> (PlantSide, ControllerSide) {
    let plant = PlantSide::new(s, &SafetySettings::default(), &Schedule::default())
        .expect("plant side")
        .publishing_lengths();
    (plant, ControllerSide::new(s).expect("controller side"))
}

/// The valid state samples of a closed-loop run of `ticks` (the plant stepped with the
/// controller's answers), replayed open-loop below.
fn valid_states(s: &Scenario, ticks: u64) -> Vec<StateSample> {
    let (mut plant, mut controller) = closed_loop(s);
    let mut out = Vec::new();
    for k in 0..ticks {
        let shown = plant.sense(k);
        let st = sample(&shown, *plant.lengths_m(), 1_000 + 10 * k);
        let (t, _) = answer(&mut controller, &st, st.sent_ns + 1);
        controller.end_tick();
        let command = convert::command(&t, k, st.sent_ns);
        let accepted = (plant.receive(k, &command) == Receipt::Accepted).then_some(command);
        let inputs = TickInputs {
            desired_m: s.trajectory.at(shown.t_s).position_m,
            disturbance_n: s.disturbance.at(shown.t_s),
        };
        plant.step(k, accepted, false, &inputs, None);
        out.push(st);
    }
    out
}

/// What an answer says, without the clock's stamps.
fn content(t: &TensionSample) -> [u64; 20] {
    let mut v = [0; 20];
    v[0] = t.tick;
    v[1] = t.state_sent_ns;
    v[2] = t.gains_version;
    v[3] = t.status;
    v[4] = t.states_missed;
    let floats = t
        .tensions_n
        .iter()
        .chain(&t.force_n)
        .chain([&t.force_error_n])
        .chain(&t.estimated_position_m)
        .chain(&t.estimated_velocity_m_s);
    for (slot, x) in v[5..].iter_mut().zip(floats) {
        *slot = x.to_bits();
    }
    v
}

// ---- The doc's table ---------------------------------------------------------------------

/// One row of the rules table in docs/ipc.md.
#[derive(Debug)]
struct Row {
    sample: String,
    fields: Vec<String>,
    /// `(mode, refuse, values)`: mode "" for both ways of reading.
    tests: Vec<(String, bool, Vec<String>)>,
}

fn rules_table() -> Vec<Row> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/ipc.md")).expect("docs/ipc.md");
    let start = doc
        .lines()
        .position(|l| l.starts_with("| sample | field | rule |"))
        .expect("docs/ipc.md has the rules table (`| sample | field | rule | ...`)");
    doc.lines()
        .skip(start + 2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let ticks = |c: &str| -> Vec<String> { c.split('`').skip(1).step_by(2).map(str::to_string).collect() };
            let tests = cells[5]
                .split(';')
                .map(str::trim)
                .filter(|t| !t.is_empty() && *t != "-")
                .map(|t| {
                    let (mode, rest) = match t.split_once(": ") {
                        Some((m, r)) => (m.to_string(), r),
                        None => (String::new(), t),
                    };
                    let (verb, values) = rest.split_once(' ').unwrap_or((rest, ""));
                    let refuse = match verb {
                        "refused" => true,
                        "ignored" => false,
                        other => panic!("{l}: {other:?} is neither refused nor ignored"),
                    };
                    let values = values
                        .split(',')
                        .map(|v| v.trim().trim_matches('`').to_string())
                        .collect();
                    (mode, refuse, values)
                })
                .collect();
            Row {
                sample: ticks(cells[1]).concat(),
                fields: ticks(cells[2]),
                tests,
            }
        })
        .collect()
}

/// `value` (a token of the table) as a u64 field's new value; `valid` the field's valid value,
/// `last` the last tick taken.
fn u64_token(token: &str, valid: u64, last: u64) -> u64 {
    match token {
        "max" => u64::MAX,
        "last" => last,
        "last-1" => last - 1,
        "k+1" => valid + 1,
        t if t.starts_with("0x") => u64::from_str_radix(&t[2..], 16).expect(t),
        t if t.starts_with('+') => valid + t[1..].parse::<u64>().expect(t),
        t => t.parse().unwrap_or_else(|_| panic!("{t:?} is not a u64 token")),
    }
}

fn f64_token(token: &str, valid: f64) -> f64 {
    match token {
        "nan" => f64::NAN,
        "inf" => f64::INFINITY,
        "-inf" => f64::NEG_INFINITY,
        t if t.starts_with('+') => valid + t[1..].parse::<f64>().expect(t),
        t => t.parse().unwrap_or_else(|_| panic!("{t:?} is not an f64 token")),
    }
}

/// Sets `field` of a state sample (element 0 of an array) from `token`.
fn set_state(st: &mut StateSample, field: &str, token: &str, last: u64) {
    let f = |v: f64| f64_token(token, v);
    match field {
        "tick" => st.tick = u64_token(token, st.tick, last),
        "scheduled_ns" => st.scheduled_ns = u64_token(token, st.scheduled_ns, last),
        "sent_ns" => st.sent_ns = u64_token(token, st.sent_ns, last),
        "flags" => st.flags = u64_token(token, st.flags, last),
        "t_s" => st.t_s = f(st.t_s),
        "period_s" => st.period_s = f(st.period_s),
        "position_m" => st.position_m[0] = f(st.position_m[0]),
        "velocity_m_s" => st.velocity_m_s[0] = f(st.velocity_m_s[0]),
        "cable_lengths_m" => st.cable_lengths_m[0] = f(st.cable_lengths_m[0]),
        "cable_rates_m_s" => st.cable_rates_m_s[0] = f(st.cable_rates_m_s[0]),
        other => panic!("no StateSample field {other}"),
    }
}

fn set_tension(t: &mut TensionSample, field: &str, token: &str) {
    let f = |v: f64| f64_token(token, v);
    let u = |v: u64| u64_token(token, v, 0);
    match field {
        "tick" => t.tick = u(t.tick),
        "state_sent_ns" => t.state_sent_ns = u(t.state_sent_ns),
        "received_ns" => t.received_ns = u(t.received_ns),
        "sent_ns" => t.sent_ns = u(t.sent_ns),
        "gains_version" => t.gains_version = u(t.gains_version),
        "status" => t.status = u(t.status),
        "states_missed" => t.states_missed = u(t.states_missed),
        "tensions_n" => t.tensions_n[0] = f(t.tensions_n[0]),
        "force_n" => t.force_n[0] = f(t.force_n[0]),
        "force_error_n" => t.force_error_n = f(t.force_error_n),
        "estimated_position_m" => t.estimated_position_m[0] = f(t.estimated_position_m[0]),
        "estimated_velocity_m_s" => t.estimated_velocity_m_s[0] = f(t.estimated_velocity_m_s[0]),
        other => panic!("no TensionSample field {other}"),
    }
}

fn set_disturbance(d: &mut DisturbanceSample, field: &str, token: &str) {
    let f = |v: f64| f64_token(token, v);
    match field {
        "seq" => d.seq = u64_token(token, d.seq, 0),
        "kind" => d.kind = u64_token(token, d.kind, 0),
        "amplitude_n" => d.amplitude_n[0] = f(d.amplitude_n[0]),
        "omega_rad_s" => d.omega_rad_s = f(d.omega_rad_s),
        "start_s" => d.start_s = f(d.start_s),
        "fault_seed" => d.fault_seed = u64_token(token, d.fault_seed, 0),
        "fault_count" => d.fault_count = u64_token(token, d.fault_count, 0),
        other => panic!("no settable DisturbanceSample field {other}"),
    }
}

fn set_gains(g: &mut GainsSample, field: &str, token: &str, newest: u64) {
    let f = |v: f64| f64_token(token, v);
    match field {
        "version" => g.version = u64_token(token, g.version, newest),
        "kp" => g.kp[0] = f(g.kp[0]),
        "ki" => g.ki[0] = f(g.ki[0]),
        "kd" => g.kd[0] = f(g.kd[0]),
        "ko" => g.ko[0] = f(g.ko[0]),
        "c" => g.c[0] = f(g.c[0]),
        "ks" => g.ks[0] = f(g.ks[0]),
        other => panic!("no GainsSample field {other}"),
    }
}

/// A controller that took ticks 0..=5 of a run, and the run's tick 6.
fn controller_at_tick_6(encoders: bool) -> (ControllerSide, StateSample) {
    let s = scenario(encoders);
    let states = valid_states(&s, 7);
    let mut side = ControllerSide::new(&s).expect("controller side");
    for st in &states[..6] {
        answer(&mut side, st, st.sent_ns);
        side.end_tick();
    }
    (side, states[6])
}

/// Whether the state row's test holds; a message when not.
fn state_case(field: &str, mode: &str, refuse: bool, token: &str) -> Result<(), String> {
    let modes: &[bool] = match mode {
        "" => &[false, true],
        "truth" => &[false],
        "encoders" => &[true],
        m => return Err(format!("unknown mode {m:?}")),
    };
    for &encoders in modes {
        let (side, valid) = controller_at_tick_6(encoders);
        let mut bad = valid;
        set_state(&mut bad, field, token, 5);
        let (mut a, mut b) = (side.clone(), side);
        let (got, refusal) = answer(&mut a, &bad, valid.sent_ns);
        let (want, _) = answer(&mut b, &valid, valid.sent_ns);
        let said = if refuse {
            let named = refusal.map(|r| r.field());
            if got.status == TENSION_NO_COMMAND && named == Some(field) && got.tensions_n == [0.0; 4] {
                continue;
            }
            format!("answered with status {} (refusal {named:?})", got.status)
        } else {
            let mut same = got;
            same.state_sent_ns = want.state_sent_ns;
            if content(&same) == content(&want) {
                continue;
            }
            format!("answered {got:?}, not as the valid sample, {want:?}")
        };
        return Err(format!("StateSample {field} = {token} (encoders: {encoders}): {said}"));
    }
    Ok(())
}

/// A plant side at tick 3 and a valid answer to it (its state sent at 100 ns).
fn plant_at_tick_3() -> (PlantSide, TensionSample) {
    let s = Scenario::paper();
    let mut p = PlantSide::new(&s, &SafetySettings::default(), &Schedule::default()).expect("plant side");
    for k in 0..3 {
        p.sense(k);
        let inputs = TickInputs {
            desired_m: s.initial.position_m,
            disturbance_n: Vec3::zeros(),
        };
        p.step(k, None, false, &inputs, None);
    }
    p.sense(3);
    let t = TensionSample {
        tick: 3,
        state_sent_ns: 100,
        received_ns: 110,
        sent_ns: 120,
        gains_version: 0,
        status: TENSION_OK,
        states_missed: 0,
        tensions_n: [20.0, 21.0, 22.0, 23.0],
        force_n: [0.0, 0.0, 49.0],
        force_error_n: 0.0,
        estimated_position_m: [2.0, 2.0, 1.0],
        estimated_velocity_m_s: [0.0; 3],
    };
    (p, t)
}

fn tension_case(field: &str, refuse: bool, token: &str) -> Result<(), String> {
    let (mut p, mut t) = plant_at_tick_3();
    set_tension(&mut t, field, token);
    let receipt = p.receive(3, &convert::command(&t, 3, 100));
    let refused = matches!(receipt, Receipt::Refused(_) | Receipt::Early);
    if refused == refuse {
        Ok(())
    } else {
        Err(format!("TensionSample {field} = {token}: {receipt:?}"))
    }
}

fn disturbance_case(field: &str, refuse: bool, token: &str) -> Result<(), String> {
    // Every slot in use, so that a count past them is refused for itself, not for an empty slot.
    let full = Schedule {
        seed: 1,
        faults: vec![
            cdpr_model::fault::Fault {
                kind: cdpr_model::fault::FaultKind::Stuck,
                start_s: 1.0,
                duration_s: 0.5,
            };
            cdpr_model::fault::MAX_FAULTS
        ],
    };
    let mut d = convert::disturbance_sample(7, &Disturbance::paper(), &full).expect("a definition");
    assert!(Simulation::accepts(&d), "the valid definition");
    assert_eq!(d.kind, DISTURBANCE_SINUSOID);
    set_disturbance(&mut d, field, token);
    if Simulation::accepts(&d) != refuse {
        Ok(())
    } else {
        Err(format!("DisturbanceSample {field} = {token}: accepted {}", !refuse))
    }
}

fn gains_case(field: &str, refuse: bool, token: &str) -> Result<(), String> {
    let (mut side, _) = controller_at_tick_6(true);
    let newest = 1_000;
    side.offer_gains(newest, Gains::paper())
        .map_err(|e| format!("a valid push refused: {e}"))?;
    let mut g = convert::gains_sample(newest + 1, &Gains::paper());
    set_gains(&mut g, field, token, newest);
    let offered = side.offer_gains(g.version, convert::gains(&g));
    if offered.is_err() == refuse {
        Ok(())
    } else {
        Err(format!("GainsSample {field} = {token}: {offered:?}"))
    }
}

/// Every field of the samples that cross the boundary has a row; every row's tested values
/// are answered as the row says.
#[test]
fn the_rules_table_in_docs_ipc_md_is_what_the_code_does() {
    let rows = rules_table();
    let layouts: [(&str, &[&str]); 5] = [
        (
            "StateSample",
            &[
                "tick",
                "scheduled_ns",
                "sent_ns",
                "flags",
                "t_s",
                "period_s",
                "position_m",
                "velocity_m_s",
                "cable_lengths_m",
                "cable_rates_m_s",
            ],
        ),
        (
            "TensionSample",
            &[
                "tick",
                "state_sent_ns",
                "received_ns",
                "sent_ns",
                "gains_version",
                "status",
                "states_missed",
                "tensions_n",
                "force_n",
                "force_error_n",
                "estimated_position_m",
                "estimated_velocity_m_s",
            ],
        ),
        (
            "DisturbanceSample",
            &[
                "seq",
                "kind",
                "amplitude_n",
                "omega_rad_s",
                "start_s",
                "fault_seed",
                "fault_count",
                "faults",
            ],
        ),
        ("GainsSample", &["version", "kp", "ki", "kd", "ko", "c", "ks"]),
        ("StopSample", &["pid"]),
    ];
    for (sample, fields) in layouts {
        for field in fields {
            assert!(
                rows.iter()
                    .any(|r| r.sample == sample && r.fields.iter().any(|f| f == field)),
                "docs/ipc.md's rules table has no row for {sample}.{field}"
            );
        }
    }
    // Each state rule of the code is a row that refuses.
    for rule in RULES {
        assert!(
            rows.iter().any(|r| r.sample == "StateSample"
                && r.fields.iter().any(|f| f == rule)
                && r.tests.iter().any(|t| t.1)),
            "the state rule on {rule} has no row with refused values"
        );
    }
    let mut failures = Vec::new();
    let mut tried = 0;
    for row in &rows {
        for (mode, refuse, values) in &row.tests {
            for field in &row.fields {
                for token in values {
                    tried += 1;
                    let case = match row.sample.as_str() {
                        "StateSample" => state_case(field, mode, *refuse, token),
                        "TensionSample" => tension_case(field, *refuse, token),
                        "DisturbanceSample" => disturbance_case(field, *refuse, token),
                        "GainsSample" => gains_case(field, *refuse, token),
                        other => Err(format!("{other}: rows of this sample carry no tested values")),
                    };
                    failures.extend(case.err());
                }
            }
        }
    }
    assert!(
        tried > 40,
        "only {tried} values tested: the table lost its test column?"
    );
    eprintln!("{tried} values of docs/ipc.md's rules table tested");
    assert!(
        failures.is_empty(),
        "docs/ipc.md and the code disagree:\n{}",
        failures.join("\n")
    );
}

// ---- Runs with bad samples ---------------------------------------------------------------

/// A bad state: which field, which value.
#[derive(Debug, Clone, Copy)]
enum BadState {
    /// A copy of an earlier sample (the tick repeats, or goes back): extra, not in place.
    Earlier { back: u64 },
    /// The tick's own sample, broken in one field: in place of the valid one.
    Broken { field: usize, value: f64 },
}

fn bad_state() -> impl Strategy<Value = BadState> {
    let value = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-1.0),
        Just(1e9),
        Just(-1e-3),
        -10.0..10.0f64
    ];
    prop_oneof![
        (0u64..4).prop_map(|back| BadState::Earlier { back }),
        (0usize..7, value).prop_map(|(field, value)| BadState::Broken { field, value }),
    ]
}

/// `valid` broken as `bad` says; `None` when the break happens to leave it valid (a random
/// value that is in range, in a field this controller does not read).
fn broken(valid: &StateSample, field: usize, value: f64) -> StateSample {
    let mut s = *valid;
    match field {
        0 => s.flags |= 4 << (value.abs() as u64 % 60),
        1 => {
            s.t_s = if value.is_finite() {
                s.t_s + value.abs().max(1e-6)
            } else {
                value
            }
        }
        2 => s.period_s = if value == s.period_s { -1.0 } else { value },
        3 => s.position_m[(value.abs() as usize) % 3] = if value.is_finite() { 4.001 + value.abs() } else { value },
        4 => s.velocity_m_s[1] = if value.is_finite() { 11.0 + value.abs() } else { value },
        5 => s.cable_lengths_m[2] = if value.is_finite() { -value.abs() - 1e-3 } else { value },
        _ => s.cable_lengths_m[0] = if value.is_finite() { 7.0 + value.abs() } else { value },
    }
    s
}

/// Runs `stream` through a fresh controller side (gains pushed at the ticks given) and
/// returns every answer; checks that nothing unsafe leaves.
fn answers(
    s: &Scenario,
    rules: Option<StateRules>,
    stream: &[StateSample],
    pushes: &[(u64, u64, Gains)],
) -> Vec<TensionSample> {
    let mut side = ControllerSide::new(s).expect("controller side");
    if let Some(r) = rules {
        side = side.with_rules(r);
    }
    let mut out = Vec::with_capacity(stream.len());
    for st in stream {
        for (at, version, g) in pushes {
            if *at == st.tick {
                let _ = side.offer_gains(*version, *g);
            }
        }
        let (t, _) = answer(&mut side, st, st.sent_ns);
        side.end_tick();
        out.push(t);
    }
    out
}

/// Whether every answer to a valid sample in the run with bad ones (`with`, where `valid_at`
/// marks the valid samples) equals the run without them (`without`).
fn same_answers(with: &[TensionSample], valid_at: &[bool], without: &[TensionSample]) -> Result<(), String> {
    let kept: Vec<&TensionSample> = with.iter().zip(valid_at).filter(|(_, v)| **v).map(|(t, _)| t).collect();
    if kept.len() != without.len() {
        return Err(format!("{} valid answers against {}", kept.len(), without.len()));
    }
    for (a, b) in kept.iter().zip(without) {
        if content(a) != content(b) {
            return Err(format!(
                "tick {}: {a:?}\n  against, with the bad samples lost: {b:?}",
                b.tick
            ));
        }
    }
    Ok(())
}

/// Nothing that is not a safe command leaves: an OK answer is finite, any other carries zeros.
fn all_safe(answers: &[TensionSample]) -> Result<(), String> {
    for t in answers {
        let ok = match t.status {
            TENSION_OK => t.tensions_n.iter().chain(&t.force_n).all(|v| v.is_finite()),
            TENSION_NO_COMMAND => t.tensions_n == [0.0; 4] && t.force_n == [0.0; 3],
            _ => false,
        };
        if !ok {
            return Err(format!("tick {}: unsafe answer {t:?}", t.tick));
        }
    }
    Ok(())
}

/// Whether a break of `field` (of [`broken`]) is in a field the controller reads.
fn read_by(field: usize, encoders: bool) -> bool {
    match field {
        3 | 4 => !encoders,
        5 | 6 => encoders,
        _ => true,
    }
}

/// The run with bad samples at `(tick, bad)` (a break in a field the controller does not read
/// leaves a valid sample, kept in both runs), the valid samples' marks, and the run with the
/// bad ones lost.
fn with_bad(
    valid: &[StateSample],
    bad: &[(usize, BadState)],
    encoders: bool,
) -> (Vec<StateSample>, Vec<bool>, Vec<StateSample>) {
    let mut stream = Vec::new();
    let mut marks = Vec::new();
    let mut lost = Vec::new();
    let mut delivered: Vec<usize> = Vec::new();
    for (k, st) in valid.iter().enumerate() {
        let mut sent = *st;
        let mut replaced = false;
        for (_, b) in bad.iter().filter(|(at, _)| *at == k) {
            match *b {
                BadState::Earlier { back } => {
                    // A copy of a sample the controller took: the tick repeats or goes back.
                    let n = delivered.len();
                    if n > 0 {
                        let from = delivered[n.saturating_sub(1 + back as usize)];
                        stream.push(valid[from]);
                        marks.push(false);
                    }
                }
                BadState::Broken { field, value } if read_by(field, encoders) => {
                    stream.push(broken(st, field, value));
                    marks.push(false);
                    replaced = true;
                }
                // Not read: the broken copy is the tick's sample, answered as the valid one.
                BadState::Broken { field, value } => sent = broken(&sent, field, value),
            }
        }
        if replaced {
            // In the other run this tick was lost in transit.
            continue;
        }
        stream.push(sent);
        marks.push(true);
        lost.push(*st);
        delivered.push(k);
    }
    (stream, marks, lost)
}

/// A gains push: at which tick, its version, its gains.
type Push = (u64, u64, Gains);

/// The pushes of a run: valid ones, and bad ones (version 0, not newer, a bad value) that the
/// other run never sees.
fn pushes(bad_pushes: &[(u64, u8)]) -> (Vec<Push>, Vec<Push>) {
    let good = Gains::paper();
    // The valid push at tick 1, which both runs see (bad samples come from tick 2 on).
    let mut with = vec![(1, 10, good)];
    let without = with.clone();
    for &(at, kind) in bad_pushes {
        let mut g = good;
        let version = match kind % 4 {
            0 => 0,
            1 => 10,
            2 => 5,
            _ => {
                g.kp.x = f64::NAN;
                11
            }
        };
        with.push((at, version, g));
    }
    (with, without)
}

const TICKS: u64 = 240;

/// Cases per property: 24 in the suite, `PROPTEST_CASES` by hand (e.g. 5000).
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// Bad states and bad pushes at random places: no panic, nothing unsafe leaves, and every
    /// valid sample is answered bit for bit as in the run where the bad ones were lost.
    #[test]
    fn bad_samples_are_answered_as_if_lost(
        encoders in any::<bool>(),
        bad in prop::collection::vec((2usize..TICKS as usize, bad_state()), 0..12),
        bad_pushes in prop::collection::vec((2u64..TICKS, any::<u8>()), 0..4),
    ) {
        let s = scenario(encoders);
        let valid = valid_states(&s, TICKS);
        let (stream, marks, lost) = with_bad(&valid, &bad, encoders);
        let (p_with, p_without) = pushes(&bad_pushes);
        let a = answers(&s, None, &stream, &p_with);
        let b = answers(&s, None, &lost, &p_without);
        prop_assert_eq!(all_safe(&a), Ok(()));
        prop_assert_eq!(same_answers(&a, &marks, &b), Ok(()));
    }

    /// Bad tension samples among the valid answers of a closed-loop run: the plant applies
    /// exactly what it applies when they are lost, and never a value that is not finite.
    #[test]
    fn bad_tensions_are_applied_as_if_lost(
        bad in prop::collection::vec((1u64..TICKS, 0u8..9, prop_oneof![Just(f64::NAN), Just(-1.0), Just(1e4), -10.0..10.0f64]), 0..12),
    ) {
        let s = scenario(true);
        let with = plant_run(&s, &bad, true);
        let without = plant_run(&s, &bad, false);
        prop_assert_eq!(with.1, 0, "a value that is not finite was applied");
        prop_assert!(with.0 == without.0, "the applied tensions differ");
    }
}

/// A closed-loop run of the plant side with the controller's answers, and bad tension samples
/// `(tick, kind, value)` sent before the tick's own answer (kind 0: the own answer is replaced
/// by a broken copy), or (`sent` false) the same run with the bad ones lost; returns the applied
/// tensions' bits and the ticks a non-finite one reached the integrator.
fn plant_run(s: &Scenario, bad: &[(u64, u8, f64)], sent: bool) -> (Vec<[u64; 4]>, u64) {
    let include = sent;
    let (mut plant, mut controller) = closed_loop(s);
    let mut applied = Vec::new();
    for k in 0..TICKS {
        let shown = plant.sense(k);
        let sent = 1_000 + 10 * k;
        let st = sample(&shown, *plant.lengths_m(), sent);
        let (t, _) = answer(&mut controller, &st, sent + 1);
        let t = TensionSample {
            received_ns: sent + 1,
            sent_ns: sent + 2,
            ..t
        };
        controller.end_tick();
        let mut arriving = Vec::new();
        let mut own_lost = false;
        for &(_, kind, v) in bad.iter().filter(|b| b.0 == k) {
            own_lost |= kind == 0;
            if !include {
                continue;
            }
            let mut b = t;
            match kind {
                0 => b.tensions_n[1] = f64::NAN,
                1 => b.status = 2 + v.abs() as u64,
                2 => b.tensions_n[0] = if v.is_finite() { 1e3 + 1.0 + v.abs() } else { v },
                3 => b.force_n[2] = f64::NAN,
                4 => b.force_error_n = -1.0 - v.abs(),
                5 => b.state_sent_ns += 1,
                6 => b.sent_ns = b.received_ns - 1,
                7 => b.tick = k + 1,
                _ => b.estimated_velocity_m_s[0] = f64::INFINITY,
            }
            arriving.push(b);
        }
        if !own_lost {
            arriving.push(t);
        }
        // A second answer to the tick, after the own one: refused whatever it says.
        if include && !own_lost && bad.iter().any(|b| b.0 == k && b.1 == 1) {
            arriving.push(TensionSample {
                tensions_n: [1.0; 4],
                ..t
            });
        }
        let mut accepted = None;
        for a in &arriving {
            let command = convert::command(a, k, sent);
            if plant.receive(k, &command) == Receipt::Accepted {
                accepted = Some(command);
            }
        }
        let inputs = TickInputs {
            desired_m: s.trajectory.at(shown.t_s).position_m,
            disturbance_n: s.disturbance.at(shown.t_s),
        };
        let out = plant.step(k, accepted, false, &inputs, None);
        applied.push(out.applied_n.map(f64::to_bits).into());
    }
    (applied, plant.books().nan_applied)
}

// ---- Mutation check ----------------------------------------------------------------------

/// Each state rule switched off in turn: the cases of the table and a run with bad samples
/// catch its absence (an answer that differs from the lost sample's, or an unsafe one).
#[test]
fn switching_off_any_state_rule_is_caught() {
    let mut caught = Vec::new();
    for (rule, field) in RULES.iter().enumerate().skip(1) {
        // The flags' rule is the wire's (convert): its mutant is a deleted check there, which
        // the table's refused flags values catch; here the model's rules.
        let mut found = false;
        for encoders in [false, true] {
            let s = scenario(encoders);
            let rules = StateRules {
                disabled: 1 << rule,
                ..*ControllerSide::new(&s).expect("controller side").rules()
            };
            let valid = valid_states(&s, 120);
            let bads: Vec<(usize, BadState)> = (0..7)
                .flat_map(|f| [f64::NAN, 20.0, -1.0].map(|v| BadState::Broken { field: f, value: v }))
                .chain((0..3).map(|back| BadState::Earlier { back }))
                .enumerate()
                .map(|(i, b)| (10 + 4 * i, b))
                .collect();
            let (stream, marks, lost) = with_bad(&valid, &bads, encoders);
            let a = answers(&s, Some(rules), &stream, &[]);
            let b = answers(&s, Some(rules), &lost, &[]);
            if all_safe(&a).is_err() || same_answers(&a, &marks, &b).is_err() {
                found = true;
            }
        }
        assert!(found, "with the rule on {field} switched off, no case noticed");
        caught.push(*field);
    }
    eprintln!(
        "mutants (one state rule off each): {} tried, {} caught: {caught:?}",
        RULES.len() - 1,
        caught.len()
    );
}
