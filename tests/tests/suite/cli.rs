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
        // The picture exists now: writing it again needs --force.
        let (code, _, err) = run(&["graph", "--env", env, "--json", "--out", dot.to_str().expect("utf8")]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("exists; pass --force"), "{err}");
        let (_, json, _) = run(&["graph", "--env", env, "--json", "--out", dot.to_str().expect("utf8"), "--force"]);
        let g: Value = serde_json::from_str(&json).expect("json");
        assert_eq!(g["components"].as_array().expect("array").len(), components);
    }
}

/// `--out g.png` writes the picture there (the DOT beside it): bodies, joints, each
/// component's sensors and every actuator with its kind.
#[test]
fn graph_out_png_draws_the_sensors_and_the_actuators() {
    let png = tmp("go1-graph.png");
    let robot = gnrel_tests::repo_path("examples/robots/menagerie/go1-walk.toml");
    let (code, _, err) = run(&["--robot", robot.to_str().expect("utf8"), "graph", "--out", png.to_str().expect("utf8")]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(&std::fs::read(&png).expect("the PNG")[1..4], b"PNG");
    let dot = std::fs::read_to_string(png.with_extension("dot")).expect("the DOT beside it");
    assert_eq!(dot.matches("position servo").count(), 12, "the Go1's 12 servos: {dot}");
    assert_eq!(dot.matches("shape=note").count(), 13, "one sensor group per component: {dot}");
    assert!(dot.contains("a2 -> n") && dot.contains("label=\"FR_calf_joint\""), "{dot}");
}

#[test]
fn trace_writes_one_json_line_per_step_with_the_schema_fields() {
    let (code, out, err) =
        run(&["trace", "--env", "walker2d", "--policy", "random", "--steps", "60", "--seed", "4", "--fault", "actuator:foot_joint"]);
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
    let hc = gnrel_tests::shipped(gnrel_models::robot::BuiltIn::HalfCheetah.robot());
    let (code, _, err) = run(&["trace", "--env", "ant", "--steps", "1", "--policy", hc.to_str().expect("utf8")]);
    assert_eq!(code, 2);
    assert!(err.contains("HalfCheetah-v5 policy, not Ant-v5"), "{err}");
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
    // A broken set-up is a failure of the machine, not of what the user typed: exit 1 (2 is
    // bad input).
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("scripts/setup.sh"), "{err}");
}

/// A randomly initialised HalfCheetah policy blob written to a file.
fn random_blob_file(name: &str) -> std::path::PathBuf {
    let env = gnrel_models::env::Env::new(&gnrel_models::robot::BuiltIn::HalfCheetah.robot(), 0).expect("env");
    let tables = env.graph().topology();
    let blob = gnrel_exporter::PolicyWeights::random(tables, 32, gnrel_runtime::Aggregation::Sum, 5).to_blob().expect("blob");
    let path = tmp(name);
    std::fs::write(&path, blob).expect("write blob");
    path
}

#[test]
fn eval_runs_a_blob_on_both_engines() {
    let blob = random_blob_file("eval.gnrl");
    let p = blob.to_str().expect("utf8");
    let mut means = Vec::new();
    for engine in ["runtime", "host"] {
        let (code, out, err) = run(&["eval", "--policy", p, "--episodes", "2", "--seed", "3", "--engine", engine, "--json"]);
        assert_eq!(code, 0, "{err}");
        let v: Value = serde_json::from_str(&out).expect("json");
        assert_eq!(v["episodes"], 2);
        assert_eq!(v["env"], "HalfCheetah-v5");
        assert_eq!(v["returns"].as_array().expect("returns").len(), 2);
        means.push(v["mean"].as_f64().expect("mean"));
    }
    assert!((means[0] - means[1]).abs() <= 0.01 * means[1].abs().max(1.0), "engines disagree: {means:?}");
    let (code, out, _) = run(&["eval", "--policy", p, "--episodes", "1", "--fault", "actuator:bthigh"]);
    assert_eq!(code, 0);
    assert!(out.contains("fault actuator:bthigh") && out.contains("mean"), "{out}");
}

#[test]
fn eval_refuses_corrupt_blobs_with_the_typed_error() {
    let good = std::fs::read(random_blob_file("good.gnrl")).expect("read");
    let mut cases: Vec<(&str, Vec<u8>, &str)> = Vec::new();
    cases.push(("truncated", good[..good.len() / 3].to_vec(), "truncated"));
    cases.push(("empty", Vec::new(), "truncated"));
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x10;
    cases.push(("flipped", flipped, "CRC mismatch"));
    let mut version = good.clone();
    version[4] = 9;
    cases.push(("version", version, "unsupported blob format version 9"));
    let mut magic = good.clone();
    magic[..4].copy_from_slice(b"ZIP!");
    cases.push(("magic", magic, "not a gnrel blob"));
    for (name, bytes, want) in cases {
        let path = tmp(&format!("bad-{name}.gnrl"));
        std::fs::write(&path, bytes).expect("write");
        let (code, _, err) = run(&["eval", "--policy", path.to_str().expect("utf8"), "--episodes", "1"]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{name}: {err}");
    }
    // A policy path that names no file is bad input too.
    let (code, _, err) = run(&["eval", "--policy", "/nonexistent.gnrl"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent.gnrl: no such file"), "{err}");
}

#[test]
fn trace_with_a_blob_adds_both_engines_mu_and_conserved_relevance() {
    let blob = gnrel_tests::shipped(gnrel_models::robot::BuiltIn::HalfCheetah.robot());
    let (code, out, err) = run(&["trace", "--policy", blob.to_str().expect("utf-8"), "--steps", "30", "--seed", "2"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).expect("json")).collect();
    assert_eq!(lines.len(), 30);
    for l in &lines {
        assert_eq!(l["schema"], 3);
        assert_eq!(l["env"], "HalfCheetah-v5");
        // The shipped blob has a detector profile: each line carries its state.
        assert_eq!(l["detector"]["verdict"], "nominal", "no alarm on 30 nominal steps");
        assert_eq!(l["action"], l["runtime_action"]);
        let f = |k: &str| -> Vec<f64> { l[k].as_array().expect(k).iter().map(|x| x.as_f64().expect("number")).collect() };
        let (rt, host, mu, host_mu, absorbed) = (f("runtime_action"), f("host_action"), f("mu"), f("host_mu"), f("relevance_absorbed"));
        for j in 0..6 {
            assert!((rt[j] - host[j]).abs() <= 1e-5, "engines differ: {} vs {}", rt[j], host[j]);
            assert!((mu[j] - host_mu[j]).abs() <= 1e-4 * host_mu[j].abs().max(1.0));
            let row: f64 = l["relevance"][j].as_array().expect("row").iter().map(|x| x.as_f64().expect("r")).sum();
            assert_eq!(l["relevance"][j].as_array().map(Vec::len), Some(7), "one column per component");
            assert!(
                (row + absorbed[j] - mu[j]).abs() <= 1e-4 * mu[j].abs().max(1.0),
                "Σ R + absorbed = {} ≠ μ = {}",
                row + absorbed[j],
                mu[j]
            );
        }
    }
    // A blob of another robot than --env, and a missing file, are refused with exit 2.
    let (code, _, err) = run(&["trace", "--env", "walker2d", "--policy", blob.to_str().expect("utf-8"), "--steps", "3"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("HalfCheetah-v5 policy"), "{err}");
    let (code, _, err) = run(&["trace", "--policy", "no/such.gnrl", "--steps", "3"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("accepted: random"), "{err}");
}

#[test]
fn demo_runs_the_shipped_policy_and_names_its_heatmap() {
    let png = tmp("heat").with_extension("png");
    let (code, out, err) = run(&["demo", "--steps", "200", "--heatmap", png.to_str().expect("utf-8")]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("half_cheetah.gnrl") && !out.contains("RANDOMLY"), "{out}");
    assert!(out.contains("episode: 200 steps, return"), "{out}");
    assert!(out.contains("relevance heatmap") && out.contains("relevance shares (the runtime's live read-out, not a level)"), "{out}");
    // One level per fault: the assessment's; the shares print none of their own.
    let shares = &out[out.find("relevance shares").expect("shares")..];
    let listed = &shares[..shares.find("a fault the table has no row for").expect("the fallback's note")];
    assert!(["negligible", "minor", "major", "critical"].iter().all(|l| !listed.contains(l)), "{listed}");
    // The shipped blob's fallback thresholds are calibrated (gnrel calibrate, docs/faults.md).
    assert!(out.contains("this blob's\n  calibrated thresholds") && out.contains("measured faults"), "{out}");
    assert!(out.contains(&format!("heatmap PNG: {}", png.display())), "{out}");
    let bytes = std::fs::read(&png).expect("png written");
    assert_eq!(&bytes[1..4], b"PNG");
    // The heatmap exists now: replacing it needs --force.
    let (code, _, err) = run(&["demo", "--policy", "random", "--steps", "20", "--heatmap", png.to_str().expect("utf-8")]);
    assert_eq!(code, 2, "{err}");
    let (code, out, _) = run(&["demo", "--policy", "random", "--steps", "20", "--heatmap", png.to_str().expect("utf-8"), "--force"]);
    assert_eq!(code, 0);
    assert!(
        out.lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with(' ') && !l.contains("action \\"))
            .all(|l| l.contains("RANDOMLY") || l.contains("severity") || l.contains("heatmap")),
        "{out}"
    );
}

/// The shipped Fetch arm policy reaches its goal in ≥ 95 % of 100 deterministic episodes (the
/// goal; episodes 0–99 are not the ones it was selected on), on the runtime, and the
/// demo runs it and says whether the goal was reached.
#[test]
fn shipped_fetch_reach_policy_reaches_its_goals() {
    let blob = gnrel_tests::shipped(gnrel_models::robot::BuiltIn::FetchReach.robot());
    let blob = blob.to_str().expect("utf-8");
    let (code, out, err) = run(&["eval", "--policy", blob, "--episodes", "100", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["env"], "FetchReachJoints-v0");
    let rate = v["success_rate"].as_f64().expect("success_rate");
    assert!(rate >= 0.95, "success rate {rate}");
    assert_eq!(v["successes"].as_array().map(Vec::len), Some(100));
    let png = std::env::temp_dir().join(format!("gnrel-fetch-demo-{}.png", std::process::id()));
    let (code, out, err) = run(&["demo", "--policy", blob, "--heatmap", png.to_str().expect("utf-8"), "--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("episode: 50 steps") && out.contains("goal reached"), "{out}");
    assert!(out.contains("goal") && out.contains("robot0:shoulder_pan_joint"), "{out}");
    let _ = std::fs::remove_file(png);
}

/// The firmware check's recorded observations (`firmware/data/NAME.obs`, embedded in the
/// Cortex-M4F image) are what they say: the `obs` of the shipped policy's own closed loop,
/// `gnrel [--robot FILE] trace --policy policies/NAME.gnrl --steps 32 --seed 0`, as f32
/// little-endian.
#[test]
fn firmware_observations_are_the_shipped_policies_own_trace() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let menagerie = |file: &str| Some(root.join("examples/robots/menagerie").join(file));
    let shipped = [
        ("half_cheetah", 17, None),
        ("walker2d", 17, None),
        ("fetch_reach", 17, None),
        ("ant", 105, None),
        ("go1", 115, menagerie("go1-walk.toml")),
        ("panda", 21, menagerie("panda.toml")),
    ];
    for (name, dim, robot) in shipped {
        let blob = root.join("policies").join(format!("{name}.gnrl"));
        let mut args = Vec::new();
        if let Some(r) = &robot {
            args.extend(["--robot", r.to_str().expect("utf-8")]);
        }
        args.extend(["trace", "--policy", blob.to_str().expect("utf-8"), "--steps", "32", "--seed", "0"]);
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let mut expected = Vec::new();
        for line in out.lines() {
            let l: Value = serde_json::from_str(line).expect("json");
            for x in l["obs"].as_array().expect("obs") {
                // The runtime acts on the f32 rounding of the f64 observation.
                expected.extend_from_slice(&(x.as_f64().expect("number") as f32).to_le_bytes());
            }
        }
        let recorded = std::fs::read(root.join("firmware/data").join(format!("{name}.obs"))).expect("recorded observations");
        assert_eq!(recorded.len(), 32 * dim * 4, "{name}: 32 steps of {dim} observations");
        assert!(recorded == expected, "{name}: firmware/data differs from the policy's trace; regenerate it");
    }
}

/// Every error is one line, whatever it quotes: a file name with a newline (joined, ` | `) and a
/// terminal escape (escaped) cannot forge a second line or reach the terminal raw; a parser's multi-line report (a robot
/// file's TOML error) is joined.
#[test]
fn errors_are_one_line_with_control_characters_escaped() {
    let dir = tmp("one-line");
    std::fs::create_dir_all(&dir).expect("dir");
    let forged = dir.join("policy\nerror: forged\u{1b}[2J.gnrl");
    std::fs::write(&forged, b"not a blob").expect("write");
    let (code, _, err) = run(&["eval", "--policy", forged.to_str().expect("utf-8"), "--episodes", "1"]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(err.contains("policy | error: forged\\u{1b}[2J.gnrl") && !err.contains('\u{1b}'), "{err:?}");
    let toml = dir.join("robot.toml");
    std::fs::write(&toml, "format = \"gnrel-robot/1\"\n[robot\nname = 1\n").expect("write");
    let (code, _, err) = run(&["--robot", toml.to_str().expect("utf-8"), "graph"]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
}
