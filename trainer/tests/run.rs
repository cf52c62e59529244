//! Training runs in-process: the smoke run reaches the gradient updates, runs are
//! deterministic, a crashed run resumes to exactly the uninterrupted curve, checkpoints and
//! run directories are guarded, and a short run learns something measurable.
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_reference::PolicyWeights;
use gnrel_runtime::host::HostPolicy;
use gnrel_trainer::TrainError;
use gnrel_trainer::checkpoint::{load_checkpoint, save_checkpoint};
use gnrel_trainer::config::{InitFrom, InitKind};
use gnrel_trainer::learner::initial_learner;
use gnrel_trainer::run::{Progress, Quiet, Start};
use gnrel_trainer::{Arch, TrainConfig, train};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small, fast configuration that still exercises every part of the loop.
fn small(env: &str, steps: u64) -> TrainConfig {
    TrainConfig::smoke(env, steps, 7)
}

fn curve(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("curve.jsonl"))
        .expect("curve")
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("json line"))
        .map(|mut v| {
            // Wall-clock, the only metric allowed to differ between identical runs.
            v.as_object_mut().expect("object").remove("charts/SPS");
            v
        })
        .collect()
}

#[test]
fn smoke_run_reaches_the_updates_and_changes_the_parameters() {
    let dir = tmp("smoke");
    let cfg = small("walker2d", 700);
    let summary = train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train");
    assert_eq!(summary.updates, 500, "{summary:?}");
    let lines = curve(&dir);
    let losses: Vec<&Value> = lines.iter().filter(|l| l.get("losses/qf1").is_some()).collect();
    assert!(losses.len() >= 4, "loss lines: {}", losses.len());
    for l in &losses {
        for k in ["losses/qf1", "losses/qf2", "losses/actor", "losses/alpha", "losses/alpha_loss"] {
            assert!(l[k].as_f64().is_some_and(f64::is_finite), "{k} not finite in {l}");
        }
    }
    // α moved from its initial 1.0, and every network moved from its initialisation.
    assert!(losses.last().and_then(|l| l["losses/alpha"].as_f64()).is_some_and(|a| a < 0.99));
    let state = load_checkpoint(&dir.join("checkpoint.bin"), None).expect("checkpoint").0;
    let init = initial_learner(&cfg, &Env::new(&BuiltIn::Walker2d.robot(), 0).expect("env"));
    let moved = |a: &[f32], b: &[f32]| a.iter().zip(b).filter(|(x, y)| x != y).count() as f64 / a.len() as f64;
    assert!(moved(&state.sac.actor_p, &init.actor_p) > 0.5, "actor parameters barely changed");
    for i in 0..2 {
        assert!(moved(&state.sac.q_p[i], &init.q_p[i]) > 0.5, "critic {i} parameters barely changed");
        assert!(moved(&state.sac.q_target[i], &init.q_target[i]) > 0.5, "target {i} did not follow");
    }
    assert!(lines.iter().any(|l| l.get("charts/episodic_return").is_some()));
    assert!(lines.iter().any(|l| l.get("eval/return_mean").is_some()));
    for f in ["config.json", "curve.png", "policy.gnrl", "summary.json"] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
}

#[test]
fn same_seed_same_curve_and_a_crash_resumes_to_the_same_curve() {
    let cfg = small("walker2d", 900);
    let a = tmp("det-a");
    train(&cfg, &robot(&cfg), &a, Start::Fresh, &mut Quiet).expect("train a");
    let b = tmp("det-b");
    train(&cfg, &robot(&cfg), &b, Start::Fresh, &mut Quiet).expect("train b");
    assert_eq!(curve(&a), curve(&b), "same seed, different curves");
    // One thread per update instead of two: the same run, to the bit.
    let one = tmp("det-one");
    train(&TrainConfig { threads: 1, ..cfg.clone() }, &robot(&TrainConfig { threads: 1, ..cfg.clone() }), &one, Start::Fresh, &mut Quiet)
        .expect("train on one thread");
    assert_eq!(curve(&a), curve(&one), "one and two threads give different curves");

    // A crash at step 750 (after checkpoints at the first episode ends past 300 and 600).
    struct Crash;
    impl Progress for Crash {
        fn step(&mut self, step: u64, _: u64, _: f64, _: Option<f64>) {
            assert!(step < 750, "simulated crash");
        }
        fn line(&mut self, _: &str) {}
    }
    let c = tmp("det-c");
    let crashed = std::panic::catch_unwind(|| train(&cfg, &robot(&cfg), &c, Start::Fresh, &mut Crash));
    assert!(crashed.is_err(), "the crash did not happen");
    let saved = load_checkpoint(&c.join("checkpoint.bin"), None).expect("checkpoint survives the crash").0;
    assert!((300..750).contains(&saved.step), "checkpoint at {}", saved.step);
    train(&cfg, &robot(&cfg), &c, Start::Resume, &mut Quiet).expect("resume");
    assert_eq!(curve(&a), curve(&c), "resumed curve differs from the uninterrupted one");
    let (sa, sc) =
        (load_checkpoint(&a.join("checkpoint.bin"), None).expect("a").0, load_checkpoint(&c.join("checkpoint.bin"), None).expect("c").0);
    assert_eq!(sa.sac.actor_p, sc.sac.actor_p);
    assert_eq!(sa.replay, sc.replay);
}

#[test]
fn run_directories_and_checkpoints_are_guarded() {
    let cfg = small("walker2d", 400);
    let dir = tmp("guard");
    train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train");
    // An existing run is never overwritten without --resume or --force.
    let e = train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect_err("overwrote");
    assert!(matches!(e, TrainError::Exists(_)), "{e}");
    assert!(e.to_string().contains("--resume") && e.to_string().contains("--force"), "{e}");
    // A different configuration cannot resume it.
    let mut other = cfg.clone();
    other.width = 16;
    let e = train(&other, &robot(&other), &dir, Start::Resume, &mut Quiet).expect_err("mismatch accepted");
    assert!(matches!(e, TrainError::Mismatch(ref m) if m.contains("width")), "{e}");
    // Resuming where no checkpoint exists is an error, never a fresh start.
    let e = train(&cfg, &robot(&cfg), &tmp("empty"), Start::Resume, &mut Quiet).expect_err("resumed nothing");
    assert!(matches!(e, TrainError::NoCheckpoint { .. }), "{e}");
    // Corruption: a flipped byte, truncation, another version, not a checkpoint at all.
    let path = dir.join("checkpoint.bin");
    let good = std::fs::read(&path).expect("read");
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    let mut version = good.clone();
    version[4] = 99;
    for (what, bytes, needle) in [
        ("flipped", flipped, "CRC-32"),
        ("truncated", good[..good.len() - 100].to_vec(), "truncated"),
        ("version", version, "version 99"),
        ("garbage", b"hello".to_vec(), "not a gnrel checkpoint"),
    ] {
        std::fs::write(&path, &bytes).expect("write");
        let e = train(&cfg, &robot(&cfg), &dir, Start::Resume, &mut Quiet).expect_err(what);
        assert!(matches!(e, TrainError::Corrupt { .. }) && e.to_string().contains(needle), "{what}: {e}");
    }
    // --force replaces the run.
    std::fs::write(&path, &good).expect("restore");
    let state = load_checkpoint(&path, None).expect("load").0;
    save_checkpoint(&path, &state).expect("save");
    assert_eq!(std::fs::read(&path).expect("read"), good, "save(load(x)) != x");
    train(&cfg, &robot(&cfg), &dir, Start::Force, &mut Quiet).expect("force");
    // Bad values are refused before anything is written.
    let mut bad = cfg.clone();
    bad.sac.tau = 1.5;
    let e = train(&bad, &robot(&bad), &tmp("bad"), Start::Fresh, &mut Quiet).expect_err("tau 1.5");
    assert!(e.to_string().contains("--tau"), "{e}");
    let mut bad = cfg.clone();
    bad.env = "pendulum".into();
    let e = bad.robot(None).expect_err("pendulum");
    assert!(e.to_string().contains("half-cheetah"), "{e}");
    // The robot passed must be the configuration's.
    let e = train(&cfg, &BuiltIn::Hopper.robot(), &tmp("bad3"), Start::Fresh, &mut Quiet).expect_err("another robot");
    assert!(e.to_string().contains("the robot given is hopper"), "{e}");
}

/// Hopper, 5,000 steps: the deterministic evaluation return must rise by more than 100 over
/// the untrained policy's (which falls over at once).
#[test]
fn a_short_run_learns() {
    let mut cfg =
        TrainConfig { width: 16, critic_hidden: vec![64, 64], learning_starts: 1_000, buffer_size: 10_000, ..small("hopper", 5_000) };
    cfg.sac.batch = 64;
    (cfg.eval_every, cfg.final_eval_episodes, cfg.checkpoint_every) = (0, 2, 0);
    let dir = tmp("learn");
    let env = Env::new(&BuiltIn::Hopper.robot(), 0).expect("env");
    let mut init = initial_learner(&cfg, &env);
    let before = gnrel_trainer::evaluate::evaluate(
        &mut init,
        &mut gnrel_trainer::run::faulty_env(&cfg, &BuiltIn::Hopper.robot()).expect("env"),
        cfg.seed,
        u64::MAX >> 8,
        2,
    )
    .expect("eval")
    .return_mean;
    let summary = train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train");
    let after = summary.final_eval.return_mean;
    eprintln!("hopper, 5,000 steps: deterministic return {before:.1} → {after:.1}");
    assert!(after > before + 100.0, "no learning: {before:.1} → {after:.1}");
}

/// Every actor/critic pairing and aggregation runs end to end (the smoke test above covers the
/// default GN actor with MLP critics).
#[test]
fn every_architecture_pairing_trains() {
    for (arch, critic, agg) in [(Arch::Mlp, Arch::Mlp, "sum"), (Arch::Mlp, Arch::Gn, "mean"), (Arch::Gn, Arch::Gn, "max")] {
        let mut cfg = small("half-cheetah", 400);
        cfg.arch = arch;
        cfg.critic = critic;
        cfg.actor_hidden = vec![16, 16];
        cfg.aggregation = match agg {
            "mean" => gnrel_trainer::Aggregation::Mean,
            "max" => gnrel_trainer::Aggregation::Max,
            _ => gnrel_trainer::Aggregation::Sum,
        };
        cfg.eval_every = 0;
        let dir = tmp(&format!("pair-{arch:?}-{critic:?}"));
        let s = train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train");
        assert_eq!(s.updates, 200, "{arch:?}/{critic:?}: {s:?}");
        assert!(s.final_eval.return_mean.is_finite());
        assert_eq!(dir.join("policy.gnrl").exists(), arch == Arch::Gn, "blobs only for GN actors");
        let losses = curve(&dir).into_iter().filter(|l| l.get("losses/qf1").is_some()).count();
        assert!(losses >= 2);
    }
}

/// The shipped HalfCheetah policy (width 32), the blob a fine-tuning run starts from.
fn shipped_half_cheetah() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/half_cheetah.gnrl")
}

/// A HalfCheetah run of the shipped recipe's actor (width 32), tiny otherwise, that starts from
/// `init` and makes no update before `steps` (warm-up only).
fn from_init(init: &Path, steps: u64) -> TrainConfig {
    TrainConfig {
        width: 32,
        learning_starts: steps,
        eval_every: 0,
        checkpoint_every: 0,
        init_from: Some(InitFrom::read(init).expect("init record")),
        ..TrainConfig::smoke("half-cheetah", steps, 3)
    }
}

#[test]
fn a_run_starts_from_a_blob_or_a_checkpoint_exactly() {
    let blob = shipped_half_cheetah();
    let cfg = from_init(&blob, 150);
    assert_eq!(cfg.init_from.as_ref().map(|i| i.kind), Some(InitKind::Blob));
    let dir = tmp("init-blob");
    train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train from the blob");
    // No update was made, so the run's actor is the blob's, to the bit.
    let state = load_checkpoint(&dir.join("checkpoint.bin"), None).expect("checkpoint").0;
    let bytes = std::fs::read(&blob).expect("blob");
    let shipped = PolicyWeights::from_policy(&HostPolicy::parse(&bytes).expect("parse"));
    let graph = RobotGraph::for_robot(&BuiltIn::HalfCheetah.robot()).expect("graph");
    let ours = gnrel_trainer::export::policy_weights(&state.sac, &graph, 32, cfg.aggregation, &state.sac.actor_p).expect("gn");
    assert_eq!(ours.layers, shipped.layers, "the run's actor is not the blob's");
    let recorded: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).expect("config")).expect("json");
    assert_eq!(recorded["config"]["init_from"]["kind"], "blob");
    assert_eq!(recorded["config"]["init_from"]["crc32"], u64::from(gnrel_runtime::crc32(&bytes)));

    // From that run's checkpoint: actor, critics and targets carried over.
    let ckpt = dir.join("checkpoint.bin");
    let cfg2 = from_init(&ckpt, 100);
    let dir2 = tmp("init-ckpt");
    train(&cfg2, &robot(&cfg2), &dir2, Start::Fresh, &mut Quiet).expect("train from the checkpoint");
    let s2 = load_checkpoint(&dir2.join("checkpoint.bin"), None).expect("checkpoint 2").0;
    assert_eq!(s2.sac.actor_p, state.sac.actor_p);
    assert_eq!(s2.sac.q_p, state.sac.q_p);
    assert_eq!(s2.sac.q_target, state.sac.q_target);
}

#[test]
fn a_start_that_does_not_fit_is_refused() {
    let blob = shipped_half_cheetah();
    // Another width than the blob's.
    let cfg = TrainConfig { width: 16, ..from_init(&blob, 50) };
    let e = train(&cfg, &robot(&cfg), &tmp("init-width"), Start::Fresh, &mut Quiet).expect_err("width 16 from a width-32 blob");
    assert!(matches!(e, TrainError::Init { .. }) && e.to_string().contains("width 32"), "{e}");
    // Another robot.
    let cfg = TrainConfig { env: "walker2d".into(), ..from_init(&blob, 50) };
    let e = train(&cfg, &robot(&cfg), &tmp("init-robot"), Start::Fresh, &mut Quiet).expect_err("walker2d from a HalfCheetah blob");
    assert!(e.to_string().contains("another robot"), "{e}");
    // A file that changed since it was recorded.
    let copy = tmp("init-copy.gnrl");
    std::fs::copy(&blob, &copy).expect("copy");
    let cfg = from_init(&copy, 50);
    let mut bytes = std::fs::read(&copy).expect("read");
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&copy, &bytes).expect("write");
    let e = train(&cfg, &robot(&cfg), &tmp("init-changed"), Start::Fresh, &mut Quiet).expect_err("a changed file");
    assert!(e.to_string().contains("changed since"), "{e}");
    // Not a policy at all.
    std::fs::write(&copy, b"hello").expect("write");
    let e = InitFrom::read(&copy).expect_err("not a blob");
    assert!(e.to_string().contains("neither a gnrel policy blob"), "{e}");
}

#[test]
fn a_run_trains_and_evaluates_under_its_fault() {
    let blob = shipped_half_cheetah();
    let returns = |fault: Option<&str>| {
        let cfg = TrainConfig { fault: fault.map(str::to_owned), final_eval_episodes: 1, ..from_init(&blob, 60) };
        let dir = tmp(&format!("fault-{}", fault.unwrap_or("none").replace(':', "-")));
        train(&cfg, &robot(&cfg), &dir, Start::Fresh, &mut Quiet).expect("train").final_eval.return_mean
    };
    let (nominal, blocked) = (returns(None), returns(Some("actuator:bthigh")));
    // Blocking bthigh costs the shipped policy about half its return (docs/faults.md).
    assert!(nominal > 5000.0 && blocked < 0.7 * nominal, "nominal {nominal}, bthigh blocked {blocked}");
    // A noisy sensor fault needs the nominal spread, measured from a policy.
    let cfg = TrainConfig { fault: Some("sensor:torso:noisy=0.5".into()), ..from_init(&blob, 60) };
    let e = train(&cfg, &robot(&cfg), &tmp("fault-nospread"), Start::Fresh, &mut Quiet).expect_err("no spread");
    assert!(e.to_string().contains("--spread-from"), "{e}");
    let e = train(
        &TrainConfig { fault: Some("actuator:nope".into()), ..from_init(&blob, 60) },
        &robot(&TrainConfig { fault: Some("actuator:nope".into()), ..from_init(&blob, 60) }),
        &tmp("fault-bad"),
        Start::Fresh,
        &mut Quiet,
    )
    .expect_err("unknown actuator");
    assert!(e.is_bad_input(), "{e}");
}

/// The robot a test configuration names.
fn robot(cfg: &TrainConfig) -> Robot {
    cfg.robot(None).expect("the configuration names a robot")
}
