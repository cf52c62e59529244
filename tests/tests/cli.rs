//! The `gnrel` command line: graphs, traces and bad input.
use gnrel_tests::gnrel;
use serde_json::Value;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = gnrel().args(args).output().expect("run gnrel");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d.join(name)
}

#[test]
fn graph_prints_maps_and_writes_dot_for_every_robot() {
    for (env, components) in [("half-cheetah", 7), ("Walker2d-v5", 7), ("hopper", 4), ("ant", 13)] {
        let dot = tmp(&format!("{env}.dot"));
        let (code, out, err) = run(&["graph", "--env", env, "--out", dot.to_str().expect("utf8")]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("observation map") && out.contains("action map"), "{out}");
        let text = std::fs::read_to_string(&dot).expect("dot written");
        assert!(text.starts_with("digraph"));
        let (_, json, _) = run(&["graph", "--env", env, "--json", "--out", dot.to_str().expect("utf8")]);
        let g: Value = serde_json::from_str(&json).expect("json");
        assert_eq!(g["components"].as_array().expect("array").len(), components);
    }
}

#[test]
fn trace_writes_one_json_line_per_step_with_the_schema_fields() {
    let (code, out, err) = run(&["trace", "--env", "walker2d", "--policy", "random", "--steps", "60", "--seed", "4", "--fault", "actuator:foot_joint"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    assert_eq!(lines.len(), 60);
    for (i, l) in lines.iter().enumerate() {
        for key in ["step", "qpos", "qvel", "obs", "action", "reward", "terminated", "truncated"] {
            assert!(l.get(key).is_some(), "line {i} lacks {key}");
        }
        assert_eq!(l["step"].as_u64(), Some(i as u64));
        assert_eq!(l["qpos"].as_array().expect("qpos").len(), 9);
        assert_eq!(l["obs"].as_array().expect("obs").len(), 17);
        assert_eq!(l["applied_action"][2].as_f64(), Some(0.0), "foot_joint blocked");
    }
    // A random walker falls within 60 steps, and the trace goes on in a new episode.
    assert!(lines.iter().any(|l| l["terminated"] == true));
    assert!(lines.last().expect("line")["episode"].as_u64() > Some(0));
    // Same seed, same trace.
    let (_, again, _) = run(&["trace", "--env", "walker2d", "--steps", "60", "--seed", "4", "--fault", "actuator:foot_joint"]);
    assert_eq!(out, again);
}

#[test]
fn unknown_names_are_refused_with_the_valid_ones() {
    let (code, _, err) = run(&["graph", "--env", "humanoid"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown environment 'humanoid'") && err.contains("half-cheetah (HalfCheetah-v5)"), "{err}");
    let (code, _, err) = run(&["trace", "--env", "ant", "--steps", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("no gnrel environment") && err.contains("HalfCheetah-v5"), "{err}");
    let (code, _, err) = run(&["trace", "--env", "half-cheetah", "--steps", "1", "--fault", "sensor:tail"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown component 'tail'") && err.contains("bthigh"), "{err}");
}

#[test]
fn malformed_mjcf_shows_mujocos_error_without_panicking() {
    let bad = tmp("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><body name='a'><joint type='hinge'/><geom size='0.1'/></body></worldbody><actuator><motor joint='nope'/></actuator></mujoco>").expect("write");
    let (code, _, err) = run(&["graph", "--env", "half-cheetah", "--xml", bad.to_str().expect("utf8")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("MuJoCo could not load") && err.contains("nope"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::write(&bad, "<mujoco><worldbody>").expect("write");
    let (code, _, err) = run(&["graph", "--env", "half-cheetah", "--xml", bad.to_str().expect("utf8")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("MuJoCo could not load") && !err.contains("panicked"), "{err}");
}

#[test]
fn missing_setup_names_the_fixing_command() {
    let out = gnrel().args(["graph", "--env", "half-cheetah"]).env("GNREL_ASSETS_DIR", "/nonexistent/assets").output().expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("scripts/setup.sh"), "{err}");
}
