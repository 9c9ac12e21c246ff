//! The Python module `cdpr` (python/cdpr) as its wheel installs: its own tests in the clean venv
//! that scripts/python-module.sh makes (the test command makes it first), and its `evaluate`
//! against `tuner-proc evaluate --json` run here, on this machine, bit for bit.

use cdpr_tests::{run, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo")
        .to_path_buf()
}

/// The module venv's python (made by scripts/python-module.sh; not built here: cargo's build
/// lock is held while its tests run).
fn python() -> PathBuf {
    let venv = std::env::var_os("CDPR_MODULE_VENV").map_or_else(|| repo().join("target/cdpr-venv"), PathBuf::from);
    let py = venv.join("bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/python-module.sh (scripts/test.sh does)",
        py.display()
    );
    py
}

/// Every number of a JSON value as its bits (integers as themselves), for a comparison
/// without tolerance.
fn bits(v: &Value) -> Value {
    match v {
        Value::Number(n) if n.is_f64() => Value::String(format!("{:016x}", n.as_f64().map_or(0, f64::to_bits))),
        Value::Array(a) => Value::Array(a.iter().map(bits).collect()),
        Value::Object(o) => Value::Object(o.iter().map(|(k, v)| (k.clone(), bits(v))).collect()),
        other => other.clone(),
    }
}

#[test]
fn the_wheel_passes_the_module_s_tests_in_a_clean_venv() {
    let dir = tempfile::tempdir().expect("temp dir");
    // From a directory of its own: `import cdpr` is the installed wheel.
    let o = Command::new(python())
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(repo().join("python/cdpr/tests"))
        .current_dir(dir.path())
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .output()
        .expect("python starts");
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains(" passed"), "{}", stdout(&o));
}

#[test]
fn cdpr_evaluate_equals_tuner_proc_evaluate_json_to_the_last_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let paper = dir.path().join("paper.toml");
    let printed = run("tuner-proc", &["print-config", "--paper"]);
    assert!(printed.status.success(), "{}", stderr(&printed));
    std::fs::write(&paper, &printed.stdout).expect("paper.toml");
    // The paper's setting, and the realistic defaults with other noise and a payload 5% heavier.
    let heavier = dir.path().join("heavier.toml");
    std::fs::write(&heavier, "[realism]\nseed = 11\npayload-factor = 1.05\n").expect("heavier.toml");
    for config in [&paper, &heavier] {
        let path = config.to_str().expect("utf-8");
        let cli = run("tuner-proc", &["evaluate", "--json", "--config", path]);
        assert!(cli.status.success(), "{}", stderr(&cli));
        let module = Command::new(python())
            .args([
                "-c",
                "import cdpr, json, sys; print(json.dumps(cdpr.evaluate(sys.argv[1])))",
                path,
            ])
            .current_dir(dir.path())
            .output()
            .expect("python starts");
        assert!(module.status.success(), "{}", stderr(&module));
        let (cli, module): (Value, Value) = (
            serde_json::from_slice(&cli.stdout).expect("tuner-proc's JSON"),
            serde_json::from_slice(&module.stdout).expect("the module's JSON"),
        );
        assert_eq!(bits(&module), bits(&cli), "{path}");
    }
}
