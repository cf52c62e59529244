//! `gnrel train` and `gnrel export` from the outside: bad input, resume after `kill -9`, and the
//! exported blob, manifest and JSON dump (read back by numpy, by the runtime and by
//! `gnrel eval`).
use gnrel_tests::{gnrel, run_python};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small, fast run on Walker2d (short random episodes, so checkpoints come often).
fn small() -> Vec<String> {
    gnrel_tests::small_train(&["--eval-every", "500", "--eval-episodes", "1", "--checkpoint-every", "200"])
}

fn train(steps: u64, out: &Path, extra: &[&str]) -> Output {
    gnrel().args(small()).args(["--steps", &steps.to_string(), "--out"]).arg(out).args(extra).output().expect("run gnrel")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn curve(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("curve.jsonl"))
        .expect("curve")
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).expect("json line");
            v.as_object_mut().expect("object").remove("charts/SPS");
            v
        })
        .collect()
}

#[test]
fn bad_train_input_is_refused_with_exit_2() {
    let out = tmp("bad");
    for (args, needle) in [
        (vec!["train", "--env", "walker2d", "--steps", "10", "--bogus"], "--bogus"),
        (vec!["train", "--env", "walker2d", "--steps", "10", "--arch", "cnn"], "valid: gn, mlp"),
        (vec!["train", "--env", "walker2d", "--steps", "ten"], "ten"),
        (vec!["train", "--env", "walker2d", "--steps", "10", "--critic-hidden", "256,x"], "256,256"),
        (vec!["train", "--env", "pendulum", "--steps", "10"], "half-cheetah"),
        (vec!["train", "--env", "walker2d", "--steps", "10", "--gamma", "1.5"], "--gamma"),
        (vec!["train", "--env", "walker2d", "--steps", "10", "--resume", "--force"], "cannot be used with"),
    ] {
        let o = gnrel().args(&args).arg("--out").arg(&out).output().expect("run");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
    }
    let o = gnrel().args(["train", "--env", "walker2d", "--steps", "10", "--resume", "--out"]).arg(&out).output().expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no checkpoint"), "{}", stderr(&o));
}

#[test]
fn resume_after_kill_9_loses_nothing_beyond_the_checkpoint() {
    let full = tmp("full");
    let o = train(1500, &full, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Without --resume or --force an existing run is refused and left alone.
    let before = std::fs::read(full.join("curve.jsonl")).expect("curve");
    let o = train(1500, &full, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--resume") && stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(full.join("curve.jsonl")).expect("curve"), before);

    let killed = tmp("killed");
    let mut child =
        gnrel().args(small()).args(["--steps", "1500", "--out"]).arg(&killed).stderr(std::process::Stdio::null()).spawn().expect("spawn");
    let ckpt = killed.join("checkpoint.bin");
    let t0 = Instant::now();
    // Kill once a checkpoint past step 600 exists (the run keeps going meanwhile).
    loop {
        if let Ok((s, _)) = gnrel_trainer::checkpoint::load_checkpoint(&ckpt, None)
            && s.step >= 600
        {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint past step 600");
        assert!(child.try_wait().expect("wait").is_none(), "finished before it could be killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    let o = train(1500, &killed, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(curve(&full), curve(&killed), "the resumed curve differs from the uninterrupted run's");

    // Export both: same weights, same bytes.
    let (a, b) = (full.join("p.gnrl"), killed.join("p.gnrl"));
    for (dir, blob) in [(&full, &a), (&killed, &b)] {
        let o = gnrel()
            .arg("export")
            .arg(dir.join("checkpoint.bin"))
            .arg("--out")
            .arg(blob)
            .args(["--eval-episodes", "2"])
            .output()
            .expect("export");
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
}

#[test]
fn export_writes_blob_manifest_and_a_json_dump_numpy_can_run() {
    let dir = tmp("export");
    let o = train(700, &dir, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let blob_path = dir.join("walker.gnrl");
    let json_path = dir.join("walker.json");
    let o = gnrel()
        .arg("export")
        .arg(&dir)
        .arg("--out")
        .arg(&blob_path)
        .arg("--json")
        .arg(&json_path)
        .args(["--eval-episodes", "3"])
        .output()
        .expect("export");
    assert!(o.status.success(), "{}", stderr(&o));
    let blob = std::fs::read(&blob_path).expect("blob");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("walker.manifest.json")).expect("manifest")).expect("json");
    assert_eq!(m["format_version"], 6, "an exported blob records the model it was trained on");
    assert_eq!(m["environment"], "Walker2d-v5");
    assert_eq!(m["bytes"], blob.len());
    assert_eq!(m["graph"]["nodes"], 8);
    assert_eq!(m["layers"].as_array().map(Vec::len), Some(8));
    let params = m["parameters"].as_u64().expect("parameters") as usize;
    assert!(blob.len() <= 4 * params + 512, "{} bytes for {params} parameters", blob.len());
    let crc = u32::from_le_bytes(blob[blob.len() - 4..].try_into().expect("crc"));
    assert_eq!(m["crc32"], format!("{crc:08x}"));
    assert_eq!(m["sha256"].as_str().map(str::len), Some(64));
    let p = &m["provenance"];
    assert_eq!(p["steps"], 700);
    assert_eq!(p["seed"], 3);
    assert_eq!(p["evaluation"]["episodes"], 3);
    assert_eq!(p["evaluation"]["engine"], "runtime");

    // The manifest's evaluation is what `gnrel eval` measures on the blob.
    let o = gnrel().args(["eval", "--episodes", "3", "--seed", "0", "--json", "--policy"]).arg(&blob_path).output().expect("eval");
    assert!(o.status.success(), "{}", stderr(&o));
    let e: Value = serde_json::from_slice(&o.stdout).expect("eval json");
    let (em, pm) = (e["mean"].as_f64().expect("mean"), p["evaluation"]["return_mean"].as_f64().expect("mean"));
    assert!((em - pm).abs() <= 1e-9 * em.abs().max(1.0), "eval {em} vs manifest {pm}");

    // numpy, from the JSON dump alone, computes the runtime's actions.
    type P<'a> = gnrel_runtime::Policy<'a, 8, 7, 32, 6, 6>;
    let policy = P::parse(&blob).expect("parse");
    let mut env = gnrel_models::env::Env::new(&gnrel_models::robot::BuiltIn::Walker2d.robot(), 5).expect("env");
    let mut ws = Box::new(gnrel_runtime::Workspace::new());
    let mut obs = vec![];
    let mut actions = vec![];
    let mut o = env.reset();
    for _ in 0..20 {
        let o32: Vec<f32> = o.iter().map(|&x| x as f32).collect();
        let a: Vec<f64> = policy.act(&o32, &mut ws).expect("act").iter().map(|&x| f64::from(x)).collect();
        obs.push(o32.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
        actions.push(a.clone());
        let s = env.step(&a).expect("step");
        if s.terminated {
            break;
        }
        o = s.obs;
    }
    let r = run_python("json_forward.py", &serde_json::json!({"dump": json_path, "obs": obs}));
    let np_actions = r["action"].as_array().expect("actions");
    let mut worst = 0.0f64;
    for (a, b) in actions.iter().zip(np_actions) {
        for (x, y) in a.iter().zip(b.as_array().expect("row")) {
            worst = worst.max((x - y.as_f64().expect("f64")).abs());
        }
    }
    assert_eq!(np_actions.len(), actions.len());
    assert!(worst <= 1e-5, "numpy from the JSON dump vs runtime: {worst}");

    // Export refuses what it cannot export, with exit 2.
    let o = gnrel().arg("export").arg(dir.join("missing.bin")).arg("--out").arg(dir.join("x.gnrl")).output().expect("export");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let mut bytes = std::fs::read(dir.join("checkpoint.bin")).expect("ckpt");
    let n = bytes.len();
    bytes[n - 7] ^= 1;
    std::fs::write(dir.join("bad.bin"), &bytes).expect("write");
    let o = gnrel().arg("export").arg(dir.join("bad.bin")).arg("--out").arg(dir.join("x.gnrl")).output().expect("export");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("corrupt checkpoint"), "{}", stderr(&o));

    let mlp = tmp("mlp");
    let o = train(300, &mlp, &["--arch", "mlp"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = gnrel().arg("export").arg(&mlp).arg("--out").arg(mlp.join("x.gnrl")).output().expect("export");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("MLP"), "{}", stderr(&o));
}

#[test]
fn a_fine_tuning_run_under_a_fault_records_both() {
    let blob = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/half_cheetah.gnrl");
    let out = tmp("fine-tune");
    let base = ["train", "--env", "half-cheetah", "--width", "32", "--critic-hidden", "32,32", "--batch-size", "32", "--eval-every", "0"];
    let o = gnrel()
        .args(base)
        .args([
            "--steps",
            "60",
            "--learning-starts",
            "60",
            "--final-eval-episodes",
            "1",
            "--fault",
            "sensor:torso:noisy=0.5",
            "--init-from",
        ])
        .arg(&blob)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let c: Value = serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).expect("config")).expect("json");
    let c = &c["config"];
    assert_eq!(c["fault"], "sensor:torso:noisy=0.5");
    assert_eq!(c["init_from"]["kind"], "blob");
    assert_eq!(c["critic_warmup"], 10000, "a run from a blob warms its critics up first");
    let spread = c["fault_spread"].as_array().expect("spread");
    assert_eq!(spread.len(), 17, "one nominal spread per HalfCheetah observation");
    assert!(spread.iter().all(|s| s.as_f64().is_some_and(|s| s >= 0.0)) && spread.iter().any(|s| s.as_f64() > Some(0.1)));

    for (extra, needle) in [
        (vec!["--fault", "actuator:nope"], "nope"),
        (vec!["--fault", "sensor:torso:bias=1"], "--spread-from"),
        (vec!["--init-from", "/nonexistent/policy.gnrl"], "/nonexistent/policy.gnrl"),
        (vec!["--threads", "3"], "--threads 3"),
    ] {
        let o = gnrel().args(base).args(["--steps", "10"]).args(&extra).arg("--out").arg(tmp("fine-tune-bad")).output().expect("run");
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{extra:?}: {}", stderr(&o));
    }
}

/// A checkpoint of one task starts a run of another task of the same robot (the example
/// crawler, then a copy of its file with a target velocity): fine-tuning to a new reward. A
/// checkpoint of another graph is refused, naming it.
#[test]
fn a_checkpoint_starts_a_run_of_another_task_with_the_same_graph() {
    let dir = tmp("other-task");
    std::fs::create_dir_all(&dir).expect("dir");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/robots/crawler");
    let text = std::fs::read_to_string(example.join("crawler.toml")).expect("crawler.toml");
    let walk = dir.join("crawler-walk.toml");
    let xml = example.join("crawler.xml");
    std::fs::write(
        &walk,
        text.replace("mjcf = \"crawler.xml\"", &format!("mjcf = \"{}\"", xml.display()))
            .replace("name = \"Crawler-v1\"", "name = \"CrawlerWalk-v1\"")
            .replace("alias = \"crawler\"", "alias = \"crawler-walk\"")
            .replace("velocity_of = \"qpos[0]\"", "velocity_of = \"qpos[0]\"\ntarget_velocity = 0.5"),
    )
    .expect("write");
    let base =
        ["train", "--width", "8", "--critic-hidden", "16,16", "--batch-size", "16", "--eval-every", "0", "--final-eval-episodes", "1"];
    let first = dir.join("first");
    let o = gnrel()
        .arg("--robot")
        .arg(example.join("crawler.toml"))
        .args(base)
        .args(["--steps", "200", "--learning-starts", "100", "--out"])
        .arg(&first)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let checkpoint = first.join("checkpoint.bin");
    let second = dir.join("second");
    let o = gnrel()
        .arg("--robot")
        .arg(&walk)
        .args(base)
        .args(["--steps", "60", "--learning-starts", "30", "--init-from"])
        .arg(&checkpoint)
        .arg("--out")
        .arg(&second)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let c: Value = serde_json::from_str(&std::fs::read_to_string(second.join("config.json")).expect("config")).expect("json");
    assert_eq!(c["config"]["init_from"]["kind"], "checkpoint");
    assert!(c["config"]["env"].as_str().is_some_and(|e| e.contains("crawler-walk.toml@sha256:")), "{c}");
    // Another robot, another graph.
    let o = gnrel()
        .args(base)
        .args(["--env", "hopper", "--steps", "60", "--init-from"])
        .arg(&checkpoint)
        .arg("--out")
        .arg(dir.join("third"))
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot start from it") && stderr(&o).contains("graph"), "{}", stderr(&o));
    assert!(!dir.join("third").exists());
}

/// `--resume` continues with the run's own settings: the flags not given again are the
/// recorded ones, not the defaults; a setting given anew that differs is refused, naming it.
#[test]
fn a_resumed_run_keeps_the_settings_it_was_started_with() {
    let out = tmp("resume-settings");
    let o = train(300, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let config = || -> Value { serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).expect("config")).expect("json") };
    let before = config();
    let o = gnrel().args(["train", "--env", "walker2d", "--steps", "400", "--resume", "--out"]).arg(&out).output().expect("run");
    assert!(o.status.success(), "only --env, --steps and --out given: {}", stderr(&o));
    let after = config();
    for key in ["width", "critic_hidden", "buffer_size", "learning_starts", "eval_every", "seed"] {
        assert_eq!(after["config"][key], before["config"][key], "{key}");
    }
    assert_eq!(after["config"]["sac"], before["config"]["sac"]);
    let o = gnrel()
        .args(["train", "--env", "walker2d", "--steps", "500", "--resume", "--batch-size", "64", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("sac: checkpoint"), "{}", stderr(&o));
}

/// The model is part of the policy's identity: a run records its model's physics digest, its
/// blobs carry it (format 6), and a blob run on an edited model (the crawler's MJCF with a hip
/// gear × 10 under an unchanged robot file) is reported by every command, which goes on; a
/// resumed run refuses the changed model.
#[test]
fn a_policy_run_on_an_edited_model_is_reported_and_its_run_does_not_resume() {
    let dir = tmp("edited-model");
    std::fs::create_dir_all(&dir).expect("dir");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/robots/crawler");
    for f in ["crawler.toml", "crawler.xml"] {
        std::fs::copy(example.join(f), dir.join(f)).expect("copy");
    }
    let robot = dir.join("crawler.toml");
    let run = dir.join("run");
    let train = |extra: &[&str]| {
        gnrel()
            .arg("--robot")
            .arg(&robot)
            .args(["train", "--width", "8", "--critic-hidden", "16,16", "--batch-size", "16", "--eval-every", "0"])
            .args(["--final-eval-episodes", "1", "--learning-starts", "100", "--checkpoint-every", "100", "--out"])
            .arg(&run)
            .args(extra)
            .output()
            .expect("run")
    };
    let o = train(&["--steps", "200"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: Value = serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).expect("config")).expect("json");
    let recorded = c["model_sha256"].as_str().expect("model_sha256").to_owned();
    assert_eq!(recorded.len(), 64, "{c}");
    let blob = std::fs::read(run.join("policy.gnrl")).expect("blob");
    assert_eq!(u16::from_le_bytes([blob[4], blob[5]]), 6, "a blob with a model digest is format 6");
    let eval =
        |policy: &Path| gnrel().arg("--robot").arg(&robot).args(["eval", "--episodes", "1", "--policy"]).arg(policy).output().expect("run");
    let o = eval(&run.join("policy.gnrl"));
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));

    let xml = std::fs::read_to_string(dir.join("crawler.xml")).expect("xml");
    std::fs::write(dir.join("crawler.xml"), xml.replace("<motor gear=\"40\" joint=\"fl_hip\"", "<motor gear=\"400\" joint=\"fl_hip\""))
        .expect("edit");
    let o = eval(&run.join("policy.gnrl"));
    assert!(o.status.success(), "{}", stderr(&o));
    let said = stderr(&o);
    assert!(said.contains("warning:") && said.contains("trained on a model") && said.contains(&recorded[..16]), "{said}");
    assert!(said.contains("fault table was measured on the other model"), "{said}");
    // Exported now, the blob still records the model the run trained on.
    let exported = dir.join("exported.gnrl");
    let o = gnrel()
        .arg("--robot")
        .arg(&robot)
        .arg("export")
        .arg(&run)
        .arg("--out")
        .arg(&exported)
        .args(["--eval-episodes", "1"])
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&eval(&exported)).contains(&recorded[..16]));
    let o = train(&["--steps", "300", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("model changed since the run started"), "{}", stderr(&o));
}
