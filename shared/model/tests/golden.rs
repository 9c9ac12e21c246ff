//! Today's episode summaries, pinned bit for bit: on both plants, with and without encoders,
//! each switching law, estimator, tension distribution, integrator and controller, through the
//! scalar episode and through the tuner's lane groups (`batch::run`). The numerics are to be
//! written once, generic over the number type (issue 33); these values are what that rewrite
//! must give again, bit for bit, in place of the scalar reference it replaces.
//!
//! An arithmetic change that is meant re-pins them in a commit of its own, saying why and by
//! how much: `CDPR_BLESS=1 cargo nextest run -p cdpr-model --test golden` rewrites
//! `tests/golden/summaries.txt` (one line per scenario: its name, then each field's bits in
//! hex: itae, rmse, mae, negative steps, saturated steps, commanded activity, steps run,
//! diverged).

use cdpr_model::Vec3;
use cdpr_model::batch;
use cdpr_model::controller::{ControllerSpec, Switching};
use cdpr_model::dynamics::Integrator;
use cdpr_model::episode::{self, Reference, Summary};
use cdpr_model::gains::PidGains;
use cdpr_model::paper::Case;
use cdpr_model::realism::Sensing;
use cdpr_model::scenario::Scenario;
use cdpr_model::sensing::EstimatorKind;
use cdpr_model::tension::TensionMethod;
use std::path::PathBuf;

/// The scenarios pinned, by name.
fn scenarios() -> Vec<(String, Scenario)> {
    let paper = Scenario::paper();
    let realistic = paper.realistic();
    let mut out = Vec::new();
    for (plant, base) in [("paper", paper), ("realistic", realistic)] {
        for case in [
            Case::FuzzyPid,
            Case::FuzzyPidDisturbed,
            Case::RobustFuzzyPid,
            Case::RobustFuzzyPidDisturbed,
        ] {
            out.push((format!("{plant}/{case:?}"), case.scenario(&base)));
        }
    }
    // The other choices, one at a time, on each plant's robust disturbed case.
    for (plant, base) in [("paper", paper), ("realistic", realistic)] {
        let robust = Case::RobustFuzzyPidDisturbed.scenario(&base);
        let mut push = |name: &str, s: Scenario| out.push((format!("{plant}/robust-disturbed/{name}"), s));
        for (name, law) in [
            ("sign", Switching::Sign),
            ("boundary-layer", Switching::BoundaryLayer { width_m_s: 0.01 }),
            (
                "super-twisting",
                Switching::SuperTwisting {
                    width_m_s: 0.01,
                    time_s: 0.05,
                },
            ),
        ] {
            push(
                &format!("switching-{name}"),
                Scenario {
                    controller: robust.controller.with_switching(law),
                    ..robust
                },
            );
        }
        for (name, tension) in [
            ("pseudo-inverse", TensionMethod::PseudoInverse),
            (
                "feasible",
                TensionMethod::Feasible {
                    min_n: 1.0,
                    max_n: 150.0,
                },
            ),
            (
                "feasible-midpoint",
                TensionMethod::FeasibleMidpoint {
                    min_n: 1.0,
                    max_n: 150.0,
                },
            ),
            (
                "rate-limited",
                TensionMethod::RateLimited {
                    min_n: 1.0,
                    max_n: 150.0,
                    max_step_n: 20.0,
                },
            ),
        ] {
            push(&format!("tension-{name}"), Scenario { tension, ..robust });
        }
        push(
            "rk4",
            Scenario {
                integrator: Integrator::Rk4,
                ..robust
            },
        );
        let mut friction = robust;
        friction.plant.viscous_n_s_m = Vec3::new(0.5, 0.5, 0.5);
        friction.plant.coulomb_n = Vec3::new(0.2, 0.2, 0.2);
        push("friction", friction);
        push(
            "pid",
            Scenario {
                controller: ControllerSpec::Pid {
                    gains: PidGains::default(),
                    model_mass_kg: 5.0,
                    model_gravity_m_s2: 9.81,
                },
                ..robust
            },
        );
    }
    // With encoders (the realistic plant's own), their estimators, and without them.
    let robust = Case::RobustFuzzyPidDisturbed.scenario(&realistic);
    let mut push = |name: &str, s: Scenario| out.push((format!("realistic/robust-disturbed/{name}"), s));
    push(
        "estimator-difference",
        Scenario {
            estimator: EstimatorKind::Difference,
            ..robust
        },
    );
    push(
        "estimator-kalman",
        Scenario {
            estimator: EstimatorKind::Kalman { accel_noise_m_s2: 1.0 },
            ..robust
        },
    );
    let mut truth = robust;
    truth.realism.sensing = Sensing::Truth;
    push("true-state", truth);
    for i in 1..3 {
        let mut s = robust;
        s.realism = robust.realism.realisation(i);
        push(&format!("realisation-{i}"), s);
    }
    out
}

fn line(name: &str, s: &Summary) -> String {
    let fields: Vec<String> = s.bits().iter().map(|b| format!("{b:016x}")).collect();
    format!("{name} {}", fields.join(" "))
}

fn golden_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/summaries.txt")
}

#[test]
fn every_pinned_scenario_gives_its_summary_bit_for_bit_through_the_episode_and_the_lanes() {
    let mut lines = Vec::new();
    let mut ran: Vec<Scenario> = Vec::new();
    for (name, s) in scenarios() {
        // A choice that is its plant's default is pinned once, under the case's name.
        if ran.contains(&s) {
            continue;
        }
        ran.push(s);
        let reference = Reference::new(&s);
        let scalar = episode::run_from(&s, &reference).summary();
        // The lanes: a group of the scenario with itself (and so every lane the same run).
        let lanes = batch::run(&[s, s, s], &reference);
        for (i, l) in lanes.iter().enumerate() {
            assert_eq!(l.bits(), scalar.bits(), "{name}: lane {i} against the episode");
        }
        lines.push(line(&name, &scalar));
    }
    let text = lines.join("\n") + "\n";
    let file = golden_file();
    if std::env::var_os("CDPR_BLESS").is_some() {
        std::fs::create_dir_all(file.parent().expect("a directory")).expect("the golden directory");
        std::fs::write(&file, &text).expect("the golden file");
        return;
    }
    let pinned =
        std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e} (CDPR_BLESS=1 writes it)", file.display()));
    let pinned: Vec<&str> = pinned.lines().collect();
    let now: Vec<&str> = text.lines().collect();
    let changed: Vec<String> = now
        .iter()
        .zip(&pinned)
        .filter(|(a, b)| a != b)
        .map(|(a, b)| format!("  now    {a}\n  pinned {b}"))
        .collect();
    assert!(
        changed.is_empty() && now.len() == pinned.len(),
        "{} of {} summaries differ from the pinned ones ({} pinned):\n{}",
        changed.len(),
        now.len(),
        pinned.len(),
        changed.join("\n")
    );
}
