//! `gnrel-ros2 replay` against a real DDS implementation that ROS 2 uses: Eclipse Cyclone DDS,
//! through its Python binding (`listen.py`), subscribing to the ROS 2 topic `/diagnostics`
//! (`rt/diagnostics`, `diagnostic_msgs::msg::dds_::DiagnosticArray_`) on a random domain, over
//! loopback only (no multicast: the bridge with `--interface 127.0.0.1`, Cyclone with unicast
//! peers on 127.0.0.1). And the inputs refused before any DDS work.
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BRIDGE: &str = env!("CARGO_BIN_EXE_gnrel-ros2");
/// The HalfCheetah control period (gymnasium's `dt`: 5 frames of 0.01 s).
const DT: f64 = 0.05;
const ONSET: u64 = 200;
const STEPS: usize = 400;

fn repo(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(relative)
}

/// The `gnrel` binary of this build (beside this test's own target directory, where
/// `cargo build --workspace --bins` puts it), else of the repository's default target directory;
/// `GNREL_BIN` overrides both.
fn gnrel() -> PathBuf {
    if let Some(p) = std::env::var_os("GNREL_BIN") {
        return PathBuf::from(p);
    }
    let profile = if cfg!(debug_assertions) { "debug" } else { "release" };
    // This test runs from <target>/<profile>/deps/.
    let beside = std::env::current_exe().ok().and_then(|e| Some(e.parent()?.parent()?.join("gnrel")));
    let candidates = beside.into_iter().chain([repo("target").join(profile).join("gnrel")]);
    let found = candidates.clone().find(|p| p.is_file());
    found.unwrap_or_else(|| {
        panic!("no gnrel binary in {:?}: build it first (cargo build --release --bin gnrel)", candidates.collect::<Vec<_>>())
    })
}

/// The repo-local venv's Python (`.cargo/config.toml`'s `GNREL_PYTHON`; `scripts/setup.sh` makes it).
fn python() -> PathBuf {
    let p = std::env::var_os("GNREL_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("GNREL_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| repo(".venv/bin/python"));
    assert!(p.exists(), "{} missing: run scripts/setup.sh", p.display());
    p
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-ros2-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d.join(name)
}

/// A child killed if the test ends before it does.
struct Guard(Option<Child>);

impl Guard {
    /// Waits at most `limit` for it; past that kills it and returns `None`.
    fn wait(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let child = self.0.as_mut().expect("running");
        let start = Instant::now();
        loop {
            if let Some(status) = child.try_wait().expect("wait") {
                return Some(status);
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take()
            && c.try_wait().ok().flatten().is_none()
        {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A domain id no other run is likely to share, distinct for each `offset` below 101 within this
/// run: 1–101 (ROS 2's range that keeps clear of Linux's ephemeral ports).
fn domain(offset: u32) -> String {
    let mix = u64::from(std::process::id()).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 33;
    (1 + (mix + u64::from(offset)) % 101).to_string()
}

/// A Cyclone DDS subscriber of `rt/diagnostics` on `domain` (`listen.py`), until the first
/// STALE after data; its stdout and stderr drained as it prints (a pipe holds less than a run's
/// samples).
fn listen(domain: &str) -> (Guard, std::thread::JoinHandle<String>, std::thread::JoinHandle<String>) {
    let mut g = Guard(Some(
        Command::new(python())
            .arg(repo("ros2/tests/listen.py"))
            .args(["--domain", domain, "--loopback", "--until-stale", "--timeout", "40"])
            .env_remove("CYCLONEDDS_URI")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start listen.py"),
    ));
    let child = g.0.as_mut().expect("child");
    let (out, err) = (drain(Box::new(child.stdout.take().expect("stdout"))), drain(Box::new(child.stderr.take().expect("stderr"))));
    (g, out, err)
}

fn drain(r: Box<dyn std::io::Read + Send>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || std::io::read_to_string(r).expect("read"))
}

/// Waits for the listener and returns the samples it received.
fn received(mut g: Guard, out: std::thread::JoinHandle<String>, err: std::thread::JoinHandle<String>) -> Vec<Value> {
    let status = g.wait(Duration::from_secs(20));
    let (out, err) = (out.join().expect("stdout"), err.join().expect("stderr"));
    assert!(status.is_some_and(|s| s.success()), "listen.py: {status:?} (None: killed after 20 s): {err}; {} samples", out.lines().count());
    out.lines().map(|l| serde_json::from_str(l).expect("json")).collect()
}

/// Each received step's statuses against the levels the trace's own detector field calls for:
/// OK everywhere but on the isolated fault's component, ERROR there with its fault, mode,
/// onset, alarm step and assessment.
fn check_levels(got: &[Value], lines: &[Value]) {
    assert_eq!(got.len(), lines.len(), "every step received");
    for (i, (g, l)) in got.iter().zip(lines).enumerate() {
        let d = &l["detector"];
        let error = (d["verdict"] == "fault").then(|| format!("gnrel/{}", component(d["suspect"].as_str().expect("suspect"))));
        let statuses = g["status"].as_array().expect("status");
        assert_eq!(statuses.len(), 7, "one status per HalfCheetah component");
        for s in statuses {
            let v = &s["values"];
            assert_eq!(v["step"], i.to_string());
            assert_eq!(s["hardware_id"], "HalfCheetah-v5");
            let want = if error.as_deref() == s["name"].as_str() { 2 } else { 0 };
            assert_eq!(s["level"], want, "step {i}, {}: {}", s["name"], s["message"]);
            if want == 2 {
                let mode = d["suspect_mode"].as_str().expect("a mode at the alarm");
                assert_eq!(v["fault"], d["suspect"]);
                assert_eq!(v["mode"].as_str(), mode.split('=').next());
                assert_eq!(v["onset"], d["onset"].to_string());
                assert_eq!(v["alarm_step"], d["alarm_step"].to_string());
                let conf: f64 = v["confidence"].as_str().expect("confidence").parse().expect("number");
                assert!((conf - d["confidence"].as_f64().expect("confidence")).abs() < 1e-6);
                for key in ["expected_loss", "interval_lo", "interval_hi"] {
                    let x: f64 = v[key].as_str().unwrap_or_else(|| panic!("{key}")).parse().expect("number");
                    assert!((0.0..=1.5).contains(&x), "{key} {x}");
                }
                let bands = ["negligible", "minor", "major", "critical"];
                assert!(v["level"].as_str().is_some_and(|l| l.split('–').all(|b| bands.contains(&b))), "{}", v["level"]);
                assert!(s["message"].as_str().expect("message").starts_with("actuator:bthigh blocked"), "{}", s["message"]);
            }
        }
    }
    // OK everywhere before the alarm, ERROR on bthigh from it on.
    let alarm = lines.iter().position(|l| l["detector"]["verdict"] == "fault").expect("an alarm");
    assert!(got[..alarm].iter().all(|g| g["status"].as_array().expect("s").iter().all(|s| s["level"] == 0)));
    assert!(got[alarm..].iter().all(|g| g["status"][1]["name"] == "gnrel/bthigh" && g["status"][1]["level"] == 2));
}

fn all_stale(g: &Value) -> bool {
    g["status"].as_array().is_some_and(|s| !s.is_empty() && s.iter().all(|x| x["level"] == 3))
}

/// A trace of the shipped HalfCheetah blob: `steps` steps with `flags` (a fault, a seed).
fn trace(name: &str, steps: usize, flags: &[&str]) -> (PathBuf, Vec<Value>) {
    let out = tmp(name);
    let policy = repo("policies/half_cheetah.gnrl");
    let n = steps.to_string();
    let args = ["trace", "--policy", policy.to_str().expect("utf8"), "--steps", &n, "--out", out.to_str().expect("utf8"), "--force"];
    let o = Command::new(gnrel()).args(args).args(flags).output().expect("run gnrel trace");
    assert!(o.status.success(), "gnrel trace: {}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).expect("trace");
    let lines: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect();
    assert_eq!(lines.len(), steps);
    (out, lines)
}

/// A faulted HalfCheetah trace: bthigh blocked from step 200.
fn faulted_trace(name: &str) -> (PathBuf, Vec<Value>) {
    trace(name, STEPS, &["--fault", &format!("actuator:bthigh@{ONSET}")])
}

/// `gnrel-ros2 replay` of `trace` as fast as it goes, with no subscriber (loopback only), and
/// the arrays it printed.
fn replay_printed(trace: &Path, extra: &[&str]) -> Vec<Value> {
    let policy = repo("policies/half_cheetah.gnrl");
    let mut args = vec!["replay", "--policy", policy.to_str().expect("utf8"), "--trace", trace.to_str().expect("utf8")];
    args.extend(["--domain", "231", "--interface", "127.0.0.1", "--rate", "1e6", "--print"]);
    args.extend(extra);
    let o = bridge(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).expect("utf8").lines().map(|l| serde_json::from_str(l).expect("json")).collect()
}

fn value<'a>(status: &'a Value, key: &str) -> Option<&'a str> {
    status["values"].as_array()?.iter().find(|kv| kv["key"] == key)?["value"].as_str()
}

fn bridge(args: &[&str]) -> Output {
    Command::new(BRIDGE).args(args).stdin(Stdio::null()).output().expect("run gnrel-ros2")
}

/// The component a trace's suspect is in: HalfCheetah's actuators drive the joints of their
/// own names, which are its components.
fn component(suspect: &str) -> &str {
    suspect.split_once(':').expect("KIND:NAME").1
}

#[test]
fn a_replayed_faulted_trace_reaches_cyclone_dds_with_the_right_levels_at_the_right_steps() {
    let t0 = Instant::now();
    let (trace, lines) = faulted_trace("replayed.jsonl");
    let alarm = lines.iter().position(|l| l["detector"]["verdict"] == "fault").expect("the detector alarms on the blocked bthigh");
    assert!(alarm as u64 >= ONSET, "no alarm before the onset: {alarm}");
    assert_eq!(lines[alarm]["detector"]["suspect"], "actuator:bthigh", "isolated right");

    let domain = domain(0);
    let (listener, listen_out, listen_err) = listen(&domain);
    let mut run = Command::new(BRIDGE)
        .args(["replay", "--policy", repo("policies/half_cheetah.gnrl").to_str().expect("utf8"), "--trace", trace.to_str().expect("utf8")])
        .args(["--domain", &domain, "--interface", "127.0.0.1", "--rate", "400", "--dt", &DT.to_string()])
        .args(["--wait-subscribers", "1", "--wait-timeout", "20", "--print"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start gnrel-ros2");
    let printed_out = run.stdout.take().expect("stdout");
    let printer = std::thread::spawn(move || BufReader::new(printed_out).lines().map(|l| l.expect("line")).collect::<Vec<String>>());
    let mut bridge = Guard(Some(run));
    let status = bridge.wait(Duration::from_secs(40));
    let err = bridge.0.as_mut().and_then(|c| c.stderr.take()).map(|e| std::io::read_to_string(e).expect("stderr")).unwrap_or_default();
    assert!(status.is_some_and(|s| s.success()), "gnrel-ros2 replay: {status:?} (None: killed after 40 s): {err}");
    assert!(err.contains("first ERROR at step") && err.contains("gnrel/bthigh"), "{err}");
    let printed: Vec<Value> = printer.join().expect("printer").iter().map(|l| serde_json::from_str(l).expect("json")).collect();
    assert_eq!(printed.len(), STEPS + 1, "every step and the end printed");

    let got = received(listener, listen_out, listen_err);

    // Every step arrived, in order, as published, and then the end.
    assert_eq!(got.len(), STEPS + 1, "received {} of {} samples", got.len(), STEPS + 1);
    for (i, (g, p)) in got.iter().zip(&printed).enumerate() {
        assert_eq!((&g["sec"], &g["nanosec"]), (&p["header"]["stamp"]["sec"], &p["header"]["stamp"]["nanosec"]), "sample {i}'s stamp");
        let ps = p["status"].as_array().expect("status");
        let gs = g["status"].as_array().expect("status");
        assert_eq!(gs.len(), 7, "one status per HalfCheetah component");
        for (a, b) in gs.iter().zip(ps) {
            let values: serde_json::Map<String, Value> = b["values"]
                .as_array()
                .expect("values")
                .iter()
                .map(|kv| (kv["key"].as_str().expect("key").to_owned(), kv["value"].clone()))
                .collect();
            assert_eq!(
                (&a["level"], &a["name"], &a["message"], &a["hardware_id"]),
                (&b["level"], &b["name"], &b["message"], &b["hardware_id"])
            );
            assert_eq!(a["values"].as_object().expect("values"), &values, "sample {i}");
        }
    }

    for (i, g) in got[..STEPS].iter().enumerate() {
        let stamp = g["sec"].as_f64().expect("sec") + g["nanosec"].as_f64().expect("ns") * 1e-9;
        assert!((stamp - i as f64 * DT).abs() < 1e-6, "step {i} stamped {stamp}");
    }
    check_levels(&got[..STEPS], &lines);
    // STALE at the end.
    let end = &got[STEPS];
    assert!(all_stale(end));
    assert!(
        end["status"]
            .as_array()
            .expect("s")
            .iter()
            .all(|s| s["level"] == 3 && s["values"]["last_step"].as_str() == Some((STEPS - 1).to_string().as_str()))
    );
    assert!(t0.elapsed() < Duration::from_secs(30), "took {:?}", t0.elapsed());
}

#[test]
fn live_observations_from_cyclone_dds_give_the_replays_statuses_then_stale() {
    let (trace, lines) = faulted_trace("live.jsonl");
    let domain = domain(50);
    let (listener, listen_out, listen_err) = listen(&domain);
    let policy = repo("policies/half_cheetah.gnrl");
    let mut bridge = Guard(Some(
        Command::new(BRIDGE)
            .args([
                "live",
                "--policy",
                policy.to_str().expect("utf8"),
                "--domain",
                &domain,
                "--interface",
                "127.0.0.1",
                "--stale-after",
                "0.5",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start gnrel-ros2 live"),
    ));
    let bridge_err = drain(Box::new(bridge.0.as_mut().and_then(|c| c.stderr.take()).expect("stderr")));
    // The robot: the trace's observations from Cyclone DDS, at 400 Hz.
    let mut robot = Guard(Some(
        Command::new(python())
            .arg(repo("ros2/tests/observe.py"))
            .args(["--domain", &domain, "--loopback", "--trace", trace.to_str().expect("utf8"), "--rate", "400", "--timeout", "20"])
            .env_remove("CYCLONEDDS_URI")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start observe.py"),
    ));
    let robot_err = drain(Box::new(robot.0.as_mut().and_then(|c| c.stderr.take()).expect("stderr")));
    let published = robot.wait(Duration::from_secs(30));
    assert!(published.is_some_and(|s| s.success()), "observe.py: {published:?}: {}", robot_err.join().expect("stderr"));
    let got = received(listener, listen_out, listen_err);
    assert!(bridge.0.as_mut().expect("bridge").try_wait().expect("wait").is_none(), "the bridge runs until killed");
    drop(bridge);
    let err = bridge_err.join().expect("stderr");
    assert!(!err.contains("dropped"), "{err}");

    // STALE while waiting for the first observation (possibly), then every step, then STALE
    // half a second after the last.
    let first = got.iter().position(|g| !all_stale(g)).expect("data");
    let (steps, end) = got[first..].split_at(got.len() - first - 1);
    check_levels(steps, &lines);
    assert!(all_stale(&end[0]));
    let reason = &end[0]["status"][0]["values"]["reason"];
    assert_eq!(reason, "no observation on /gnrel/observation for 0.5 s");
    assert_eq!(end[0]["status"][0]["values"]["last_step"], (STEPS - 1).to_string());
    let stamps: Vec<f64> = steps.iter().map(|g| g["sec"].as_f64().expect("s") + g["nanosec"].as_f64().expect("ns") * 1e-9).collect();
    assert!(stamps.windows(2).all(|w| w[0] <= w[1]), "stamped with the clock");
}

#[test]
fn inputs_that_are_not_the_blobs_are_refused_before_any_dds_work() {
    let (trace, lines) = faulted_trace("refused.jsonl");
    let policy = repo("policies/half_cheetah.gnrl");
    let p = policy.to_str().expect("utf8");
    let write = |name: &str, lines: &[Value]| {
        let path = tmp(name);
        std::fs::write(&path, lines.iter().map(|l| format!("{l}\n")).collect::<String>()).expect("write");
        path
    };
    let edited = |f: &dyn Fn(&mut Value)| {
        let mut v = lines.clone();
        f(&mut v[3]);
        v
    };
    let cases: Vec<(PathBuf, &str)> = vec![
        (write("env.jsonl", &edited(&|l| l["env"] = "Walker2d-v5".into())), "a Walker2d-v5 trace; the blob is a HalfCheetah-v5 policy"),
        (
            write("obs.jsonl", &edited(&|l| l["obs"].as_array_mut().expect("obs").truncate(5))),
            "5 observation elements; the blob's policy takes 17",
        ),
        (write("schema.jsonl", &edited(&|l| l["schema"] = 2.into())), "trace schema 2"),
        (write("gap.jsonl", &edited(&|l| l["step"] = 9.into())), "does not follow step 2"),
        (write("action.jsonl", &edited(&|l| l["action"][0] = 0.125.into())), "the trace was not driven by this blob"),
        (write("detector.jsonl", &edited(&|l| l["detector"]["verdict"] = "fault".into())), "the trace was not made by this blob's runtime"),
        (write("garbage.jsonl", &[Value::from("not an object")]), "not a trace line"),
        (write("empty.jsonl", &[]), "no trace lines"),
        (std::env::temp_dir(), "not a regular file"),
        (tmp("missing.jsonl"), "no such file"),
    ];
    // A domain nothing listens on: a refused input must exit before any DDS work, so it is
    // never used.
    for (path, want) in &cases {
        let o = bridge(&[
            "replay",
            "--policy",
            p,
            "--trace",
            path.to_str().expect("utf8"),
            "--domain",
            "230",
            "--interface",
            "127.0.0.1",
            "--rate",
            "1e6",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", path.display());
        assert!(err.contains(want), "{}: wanted {want:?} in {err}", path.display());
        assert!(!err.contains("panicked"), "{err}");
    }
    // Not a blob; a device; bad flags.
    let t = trace.to_str().expect("utf8");
    for (args, want) in [
        (vec!["replay", "--policy", t, "--trace", t], "not a policy blob"),
        (vec!["replay", "--policy", "/dev/zero", "--trace", t], "not a regular file"),
        (vec!["replay", "--policy", p, "--trace", t, "--dt", "0"], "--dt 0"),
        (vec!["replay", "--policy", p, "--trace", t, "--rate", "nan"], "--rate NaN"),
        (vec!["replay", "--policy", p, "--trace", t, "--topic", "diagnostics"], "absolute"),
        (vec!["replay", "--policy", p, "--trace", t, "--domain", "233"], "at most 232"),
    ] {
        let o = bridge(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: wanted {want:?} in {err}");
    }
}

#[test]
fn each_episode_starts_the_detector_afresh() {
    // 1,300 steps: the first episode ends at 1,000 (the time limit), the second has the fault at
    // its own step 200. The replay checks every line against the trace's detector field.
    let (trace, lines) = trace("episodes.jsonl", 1300, &["--fault", &format!("actuator:bthigh@{ONSET}")]);
    let printed = replay_printed(&trace, &[]);
    assert_eq!(printed.len(), 1301);
    for (i, (p, l)) in printed.iter().zip(&lines).enumerate() {
        let alarmed = l["detector"]["verdict"] == "fault";
        assert_eq!(p["status"][1]["level"], if alarmed { 2 } else { 0 }, "step {i}");
        assert_eq!(value(&p["status"][1], "episode"), Some(if i < 1000 { "0" } else { "1" }));
    }
    assert_eq!(printed[1000]["status"][1]["level"], 0, "a new episode: no alarm");
    assert_eq!(value(&printed[1202]["status"][1], "alarm_step"), Some("202"), "the second episode's alarm, on its own clock");
}

#[test]
fn every_component_warns_while_the_relevance_drift_is_over_the_tables_threshold() {
    let (trace, _) = trace("nominal.jsonl", 1000, &["--seed", "7"]);
    // One episode's window (the default, what the threshold is for): judged once, at the last
    // step, under the threshold.
    let printed = replay_printed(&trace, &[]);
    assert!(printed[..1000].iter().all(|p| p["status"].as_array().expect("s").iter().all(|s| s["level"] == 0)));
    assert!(value(&printed[998]["status"][0], "drift").is_none() && value(&printed[999]["status"][0], "drift").is_some());
    // Windows of 100 steps: each judged as it completes; WARN on every component exactly while
    // the last window's drift is over the threshold.
    let printed = replay_printed(&trace, &["--drift-window", "100"]);
    let mut judged = 0;
    for p in &printed[..1000] {
        let s = p["status"].as_array().expect("s");
        let level = match (value(&s[0], "drift"), value(&s[0], "drift_threshold")) {
            (Some(d), Some(t)) => {
                judged += 1;
                let over = d.parse::<f32>().expect("drift") > t.parse::<f32>().expect("threshold");
                if over { 1 } else { 0 }
            }
            _ => 0,
        };
        assert!(s.iter().all(|x| x["level"] == level), "{p}");
        if level == 1 {
            assert!(s[0]["message"].as_str().expect("m").starts_with("assessment unreliable: conditions changed (relevance drift"));
        }
    }
    assert_eq!(judged, 901, "a figure from step 99 on");
}
