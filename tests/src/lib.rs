//! Helpers shared by the workspace's integration tests (in `tests/tests/`).
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// The repo-local venv's Python (from `.cargo/config.toml`), checked to exist.
pub fn python() -> PathBuf {
    let p = PathBuf::from(std::env::var("GNREL_PYTHON").unwrap_or_else(|_| env!("GNREL_PYTHON").to_owned()));
    assert!(p.exists(), "{} missing: run scripts/setup.sh", p.display());
    p
}

/// Path of a helper script in `tests/python/`.
pub fn script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python").join(name)
}

/// Runs `tests/python/<name>` with `input` on stdin and parses its stdout as JSON.
pub fn run_python(name: &str, input: &serde_json::Value) -> serde_json::Value {
    let mut child = Command::new(python())
        .arg(script(name))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start python");
    child.stdin.take().expect("stdin").write_all(input.to_string().as_bytes()).expect("write stdin");
    let out = child.wait_with_output().expect("python output");
    assert!(out.status.success(), "{name} failed: {}", out.status);
    serde_json::from_slice(&out.stdout).expect("python JSON")
}

/// The `gnrel` binary built by cargo for this test run (in `CARGO_TARGET_DIR` when the run
/// gives one).
pub fn gnrel() -> Command {
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"), PathBuf::from);
    let exe = target.join(if cfg!(debug_assertions) { "debug" } else { "release" }).join("gnrel");
    assert!(exe.exists(), "{} missing: build it first (cargo build)", exe.display());
    Command::new(exe)
}

/// The shipped trained policy of `robot` (`policies/<alias>.gnrl`, `-` as `_`: HalfCheetah,
/// Walker2d, the Fetch arm, the example robot Crawler-v1).
pub fn shipped(robot: gnrel_models::robot::Robot) -> PathBuf {
    let name = robot.spec().alias.replace('-', "_");
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies").join(format!("{name}.gnrl"));
    assert!(path.is_file(), "no shipped policy for {} ({})", robot.id(), path.display());
    path
}

/// The example robot of `examples/robots/crawler/` (docs/robots.md), loaded from its file.
pub fn crawler() -> gnrel_models::robot::Robot {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/robots/crawler/crawler.toml");
    gnrel_models::robot::Robot::load(&file).expect("the example robot file loads")
}

/// A path in the repository.
pub fn repo_path(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(relative)
}

/// A robot file of the repository (`examples/robots/…`), loaded.
pub fn robot_file(relative: &str) -> gnrel_models::robot::Robot {
    gnrel_models::robot::Robot::load(&repo_path(relative)).unwrap_or_else(|e| panic!("{relative} loads: {e}"))
}

/// The reference model (f64) of an exported policy: the same weights, topology and maps.
pub fn host_model(p: &gnrel_reference::PolicyWeights) -> gnrel_reference::GnPolicy {
    gnrel_reference::GnPolicy::new(p)
}

/// A small, fast `gnrel train` on Walker2d (short random episodes): every part of the loop in
/// seconds. `extra` flags replace the same flags of the base set; add `--steps` and `--out`.
pub fn small_train(extra: &[&str]) -> Vec<String> {
    const BASE: [&str; 21] = [
        "train",
        "--env",
        "walker2d",
        "--seed",
        "3",
        "--width",
        "8",
        "--critic-hidden",
        "32,32",
        "--batch-size",
        "32",
        "--learning-starts",
        "200",
        "--buffer-size",
        "5000",
        "--eval-every",
        "0",
        "--final-eval-episodes",
        "1",
        "--log-every",
        "100",
    ];
    let mut args = vec![BASE[0].to_owned()];
    for pair in BASE[1..].chunks(2) {
        if !extra.contains(&pair[0]) {
            args.extend(pair.iter().map(|a| (*a).to_owned()));
        }
    }
    args.extend(extra.iter().map(|a| (*a).to_owned()));
    args
}
