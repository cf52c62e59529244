//! Robot files (`docs/robots.md`): a robot from a file alone is the robot, a file robot's blob
//! is bound to its file, and every malformed file is refused with exit 2 — naming the file,
//! the key and what is wrong — before any work.
use gnrel_models::env::{Env, RewardTerms};
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_tests::{gnrel, small_train};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-robots-{}", std::process::id())).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = gnrel().args(args).output().expect("run gnrel");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

/// A copy of the shipped `robots/ant.toml` under another name is Ant-v5 step for step, bit
/// for bit: nothing of a robot is in Rust but what its file says.
#[test]
fn a_robot_from_its_file_alone_is_the_robot() {
    let dir = tmp("copy");
    let text = std::fs::read_to_string(repo().join("robots/ant.toml")).expect("ant.toml");
    let file = dir.join("my_ant.toml");
    std::fs::write(&file, text.replace("name = \"Ant-v5\"", "name = \"MyAnt-v1\"").replace("alias = \"ant\"", "alias = \"my-ant\""))
        .expect("write");
    let mine = Robot::load(&file).expect("the copy loads");
    // A name finds a robot file's robot only where that file is given: no process remembers it.
    assert_eq!(Robot::named("my-ant", Some(&mine)).ok(), Some(mine.clone()));
    assert!(Robot::from_name("my-ant").is_err(), "a robot file's name is not a built-in's");
    assert_eq!(Robot::load(&file).ok(), Some(mine.clone()), "loading the same file again gives the same robot");
    let (mut a, mut b) = (Env::new(&BuiltIn::Ant.robot(), 3).expect("ant"), Env::new(&mine, 3).expect("file ant"));
    assert_eq!(a.reset(), b.reset());
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    for t in 0..300 {
        let action: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (x, y) = (a.step(&action).expect("step"), b.step(&action).expect("step"));
        assert_eq!(x.obs, y.obs, "step {t}");
        assert_eq!(x.reward.to_bits(), y.reward.to_bits(), "step {t}");
        assert_eq!((x.terminated, x.truncated), (y.terminated, y.truncated), "step {t}");
    }
    // Joints by name are their qpos coordinates: the example robot with `joint:rootx` etc.
    // steps as with `qpos[0]`.
    let named = dir.join("crawler_named.toml");
    let example = repo().join("examples/robots/crawler");
    let text = std::fs::read_to_string(example.join("crawler.toml")).expect("crawler.toml");
    let text = text
        .replace("name = \"Crawler-v1\"", "name = \"NamedCrawler-v1\"")
        .replace("alias = \"crawler\"", "alias = \"named-crawler\"")
        .replace("mjcf = \"crawler.xml\"", &format!("mjcf = \"{}\"", s(&example.join("crawler.xml"))))
        .replace("velocity_of = \"qpos[0]\"", "velocity_of = \"joint:rootx\"")
        .replace("of = \"qpos[1]\"", "of = \"joint:rootz\"")
        .replace("of = \"qpos[2]\"", "of = \"joint:rooty\"");
    std::fs::write(&named, &text).expect("write");
    let (mut a, mut b) =
        (Env::new(&gnrel_tests::crawler(), 5).expect("crawler"), Env::new(&Robot::load(&named).expect("named"), 5).expect("env"));
    assert_eq!(a.reset(), b.reset());
    for t in 0..300 {
        let action: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (x, y) = (a.step(&action).expect("step"), b.step(&action).expect("step"));
        assert_eq!((x.obs, x.reward.to_bits(), x.terminated), (y.obs, y.reward.to_bits(), y.terminated), "step {t}");
    }
    // A target velocity t: the forward term peaks at t, weight · (t − |v − t|); the others stay.
    let target = dir.join("crawler_target.toml");
    let text = text
        .replace("name = \"NamedCrawler-v1\"", "name = \"TargetCrawler-v1\"")
        .replace("alias = \"named-crawler\"", "alias = \"target-crawler\"");
    std::fs::write(&target, text.replace("velocity_of = \"joint:rootx\"", "velocity_of = \"joint:rootx\"\ntarget_velocity = 0.05"))
        .expect("write");
    let (mut a, mut c) =
        (Env::new(&gnrel_tests::crawler(), 5).expect("crawler"), Env::new(&Robot::load(&target).expect("target"), 5).expect("env"));
    assert_eq!(a.reset(), c.reset());
    let (mut faster, mut slower) = (0, 0);
    for t in 0..300 {
        let action: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (x, y) = (a.step(&action).expect("step"), c.step(&action).expect("step"));
        assert_eq!(x.obs, y.obs, "step {t}: a reward term changes no dynamics");
        let (
            RewardTerms::Locomotion { reward_forward: v, reward_survive: s1, reward_ctrl: c1, .. },
            RewardTerms::Locomotion { reward_forward: f, reward_survive: s2, reward_ctrl: c2, .. },
        ) = (x.terms, y.terms)
        else {
            panic!("locomotion terms");
        };
        // The crawler's forward weight is 1: its plain term is the velocity itself.
        assert!((f - (0.05 - (v - 0.05).abs())).abs() < 1e-12 && (s1, c1) == (s2, c2), "step {t}: {v} {f}");
        faster += usize::from(v > 0.05);
        slower += usize::from(v < 0.05);
        if x.terminated || x.truncated {
            break;
        }
    }
    assert!(faster > 0 && slower > 0, "both sides of the peak: {faster} faster, {slower} slower");
    // The copy records its digest; the built-in does not.
    assert!(mine.file_sha256().is_some() && BuiltIn::Ant.robot().file_sha256().is_none());
    assert_eq!(Env::new(&mine, 0).expect("env").graph().topology().robot_file.len(), 32);
}

/// The built-in names read the shipped files: the example robot and the two new gymnasium
/// robots trace through the command line as the others do.
#[test]
fn ant_swimmer_and_the_example_robot_trace_from_the_command_line() {
    for args in [
        vec!["trace", "--env", "ant", "--policy", "random", "--steps", "20"],
        vec!["trace", "--env", "swimmer", "--policy", "random", "--steps", "20"],
        vec!["--robot", "examples/robots/crawler/crawler.toml", "trace", "--policy", "random", "--steps", "20"],
    ] {
        let out = gnrel().current_dir(repo()).args(&args).output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 20, "{args:?}");
    }
    let (code, out, err) = run(&["--robot", s(&repo().join("examples/robots/crawler/crawler.toml")), "graph"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("Crawler-v1: 10 nodes, 9 edges, 9 components, obs 28, actions 8"), "{out}");
    assert!(out.contains("torso_gyro") && out.contains("fl_touch") && out.contains(" body "), "sensors and the renamed torso: {out}");
}

/// One variant of the example robot's file: `edit` rewrites its text; the MJCF is the
/// example's (or `xml`).
fn variant(dir: &Path, name: &str, edit: impl Fn(String) -> String, xml: Option<&str>) -> PathBuf {
    let example = repo().join("examples/robots/crawler");
    let text = std::fs::read_to_string(example.join("crawler.toml")).expect("crawler.toml");
    let mjcf = match xml {
        Some(x) => {
            std::fs::write(dir.join(format!("{name}.xml")), x).expect("xml");
            format!("{name}.xml")
        }
        None => s(&example.join("crawler.xml")).to_owned(),
    };
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, edit(text.replace("mjcf = \"crawler.xml\"", &format!("mjcf = \"{mjcf}\"")))).expect("write");
    file
}

/// A rewrite of a robot file's text.
type Edit = Box<dyn Fn(String) -> String>;

/// The example's file made fit for a one-joint model of a test's own: no sensors, no renamed
/// torso, the health ranges on `qpos[0]`.
fn for_one_joint_model(t: String) -> String {
    t.replace("sensors = [", "# sensors = [")
        .replace("torso = \"body\"", "")
        .replace("qpos[1]\", open = [-0.3, 0.5]", "qpos[0]\", open = [-3.0, 3.0]")
        .replace("qpos[2]\", open", "qpos[0]\", open")
}

#[test]
fn malformed_robot_files_exit_2_naming_the_file_and_the_key_before_any_work() {
    let dir = tmp("malformed");
    // 33 hinged links in a chain, a motor each: one actuator over the host's 32.
    let chain = {
        let mut x = String::from("<mujoco><worldbody>");
        for i in 0..33 {
            x += &format!("<body name=\"l{i}\" pos=\"0 0 0.1\"><joint name=\"j{i}\" axis=\"0 1 0\"/><geom size=\"0.05\"/>");
        }
        x += &"</body>".repeat(33);
        x += "</worldbody><actuator>";
        for i in 0..33 {
            x += &format!("<motor joint=\"j{i}\" ctrlrange=\"-1 1\"/>");
        }
        x + "</actuator></mujoco>"
    };
    let site_actuator = r#"<mujoco><worldbody><body name="b" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0"/>
        <geom size="0.1"/><site name="s"/></body></worldbody>
        <actuator><general name="push" site="s" gear="0 0 1 0 0 0"/></actuator></mujoco>"#;
    let huge_range = r#"<mujoco><worldbody><body name="b" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0"/>
        <geom size="0.1"/></body></worldbody>
        <actuator><motor name="m" joint="j" ctrlrange="-1e308 1e308"/></actuator></mujoco>"#;
    let one_joint = |option: &str, motor: &str| {
        format!(
            r#"<mujoco>{option}<worldbody><body name="b" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0"/>
        <geom size="0.1"/></body></worldbody><actuator><motor name="m" joint="j" ctrlrange="-1 1" {motor}/></actuator></mujoco>"#
        )
    };
    let (zero_dt, negative_dt, nan_gear, nan_gain) = (
        one_joint(r#"<option timestep="0"/>"#, ""),
        one_joint(r#"<option timestep="-0.01"/>"#, ""),
        one_joint("", r#"gear="nan""#),
        r#"<mujoco><worldbody><body name="b" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0"/>
        <geom size="0.1"/></body></worldbody><actuator><position name="m" joint="j" ctrlrange="-1 1" kp="inf"/></actuator></mujoco>"#
            .to_owned(),
    );
    let cases: Vec<(&str, Edit, Option<&str>, &str, &str)> = vec![
        ("timestep-0", Box::new(for_one_joint_model), Some(zero_dt.as_str()), "robot.mjcf", "the timestep is 0e0 s"),
        ("timestep-negative", Box::new(for_one_joint_model), Some(negative_dt.as_str()), "robot.mjcf", "the timestep is -1e-2 s"),
        ("nan-gear", Box::new(for_one_joint_model), Some(nan_gear.as_str()), "robot.mjcf", "actuator 0 has a gear that is not finite"),
        (
            "infinite-gain",
            Box::new(for_one_joint_model),
            Some(nan_gain.as_str()),
            "robot.mjcf",
            "actuator 0 has a gain parameter that is not finite",
        ),
        ("frame-skip-0", Box::new(|t| t.replace("frame_skip = 5", "frame_skip = 0")), None, "task.frame_skip", "not in 1..="),
        ("nan-weight", Box::new(|t| t.replace("weight = 0.05", "weight = nan")), None, "task.ctrl_cost.weight", "not a finite weight"),
        (
            "zero-target-velocity",
            Box::new(|t| t.replace("velocity_of = \"qpos[0]\"", "velocity_of = \"qpos[0]\"\ntarget_velocity = 0.0")),
            None,
            "task.forward_reward.target_velocity",
            "not a velocity in (0, 100] m/s",
        ),
        (
            "unknown-joint",
            Box::new(|t| t.replace("velocity_of = \"qpos[0]\"", "velocity_of = \"joint:tail\"")),
            None,
            "task.forward_reward.velocity_of",
            "no joint 'tail'",
        ),
        ("unknown-body", Box::new(|t| t.replace("torso = \"body\"", "tail = \"body\"")), None, "components.tail", "no body 'tail'"),
        (
            "missing-sensor",
            Box::new(|t| t.replace("\"br_touch\"]", "\"br_touch\", \"lidar\"]")),
            None,
            "observation.sensors[5]",
            "no sensor 'lidar'",
        ),
        (
            "unknown-key",
            Box::new(|t| t.replace("frame_skip = 5", "frame_skip = 5\nframeskip = 5")),
            None,
            "task.frameskip",
            "unknown field `frameskip`",
        ),
        ("bad-format", Box::new(|t| t.replace("gnrel-robot/1", "gnrel-robot/9")), None, "format", "not a format this gnrel reads"),
        (
            "bad-range",
            Box::new(|t| t.replace("open = [-1.0, 1.0]", "open = [1.0, -1.0]")),
            None,
            "task.healthy.ranges[1]",
            "not an interval",
        ),
        (
            "long-array",
            Box::new(|t| t.replace("open = [-1.0, 1.0]", "open = [-1.0, 1.0, 5.0]")),
            None,
            "task.healthy.ranges[1].open",
            "invalid length 3, expected an array of 2 numbers",
        ),
        (
            "qpos-out-of-range",
            Box::new(|t| t.replace("{ of = \"qpos[2]\"", "{ of = \"qpos[40]\"")),
            None,
            "task.healthy.ranges[1].of",
            "11 qpos",
        ),
        ("no-mjcf", Box::new(|t| t.replace("crawler/crawler.xml", "crawler/nothing.xml")), None, "robot.mjcf", "no such file"),
        (
            "site-actuator",
            Box::new(for_one_joint_model),
            Some(site_actuator),
            "robot.mjcf (actuators)",
            "actuator 'push' has no finite control range",
        ),
        (
            "huge-control-range",
            Box::new(for_one_joint_model),
            Some(huge_range),
            "robot.mjcf (actuators)",
            "actuator 'm' has the control range [-1e308, 1e308]",
        ),
        (
            "over-capacity",
            Box::new(for_one_joint_model),
            Some(chain.as_str()),
            "robot.mjcf",
            "33 actuators (action elements): the runtime holds at most 32 (gnrel_runtime::host::MAX_ACTIONS)",
        ),
        (
            "built-in-name",
            Box::new(|t| t.replace("name = \"Crawler-v1\"", "name = \"Ant-v5\"").replace("alias = \"crawler\"", "alias = \"ant\"")),
            None,
            "robot.name",
            "built-in robot",
        ),
    ];
    for (name, edit, xml, key, why) in cases {
        let file = variant(&dir, name, edit, xml);
        let out = dir.join(format!("{name}-run"));
        for args in [
            vec!["--robot", s(&file), "train", "--steps", "10", "--out", s(&out)],
            vec!["--robot", s(&file), "graph"],
            vec!["--robot", s(&file), "trace", "--policy", "random", "--steps", "1"],
        ] {
            let (code, _, err) = run(&args);
            assert_eq!(code, 2, "{name} {args:?}: {err}");
            assert!(err.contains(s(&file)) && err.contains(&format!(": {key}: ")) && err.contains(why), "{name}: {err}");
        }
        assert!(!out.exists(), "{name}: nothing may be written for a refused robot file");
    }
    // Not a regular file, and too large.
    let (code, _, err) = run(&["--robot", s(&dir), "graph"]);
    assert!(code == 2 && err.contains("a directory, not a robot file"), "{err}");
    let big = dir.join("big.toml");
    std::fs::write(&big, vec![b'#'; 70_000]).expect("write");
    let (code, _, err) = run(&["--robot", s(&big), "graph"]);
    assert!(code == 2 && err.contains("more than the 65536"), "{err}");
}

/// Train a few hundred steps of the example robot, export it: the blob records the robot
/// file's digest (format 4), runs only with that file, and is refused without it or with an
/// edited one.
#[test]
fn a_file_robots_blob_is_bound_to_its_robot_file() {
    let dir = tmp("bound");
    let robot = repo().join("examples/robots/crawler/crawler.toml");
    let run_dir = dir.join("run");
    let mut args: Vec<String> = vec!["--robot".into(), s(&robot).into()];
    let train = small_train(&["--steps", "400", "--out", s(&run_dir)]);
    let skip: Vec<usize> = train.iter().position(|a| a == "--env").map(|i| vec![i, i + 1]).unwrap_or_default();
    args.extend(train.into_iter().enumerate().filter(|(i, _)| !skip.contains(i)).map(|(_, a)| a));
    let out = gnrel().args(&args).output().expect("train");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let config = std::fs::read_to_string(run_dir.join("config.json")).expect("config");
    assert!(config.contains("crawler.toml@sha256:"), "the run names its robot file by path and digest: {config}");
    let blob = dir.join("crawler.gnrl");
    let (code, _, err) = run(&["export", s(&run_dir), "--out", s(&blob), "--eval-episodes", "1"]);
    assert_eq!(code, 0, "export resolves the run's robot file itself: {err}");
    let bytes = std::fs::read(&blob).expect("blob");
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 6, "a file robot's blob records its file and model: format 6");
    let (code, out, err) = run(&["--robot", s(&robot), "eval", "--policy", s(&blob), "--episodes", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Crawler-v1"), "{out}");
    let (code, _, err) = run(&["eval", "--policy", s(&blob), "--episodes", "1"]);
    assert!(code == 2 && err.contains("give that file with --robot FILE"), "{err}");
    let edited = dir.join("crawler.toml");
    let text = std::fs::read_to_string(&robot)
        .expect("read")
        .replace("mjcf = \"crawler.xml\"", &format!("mjcf = \"{}\"", s(&robot.with_file_name("crawler.xml"))));
    std::fs::write(&edited, text + "\n# edited\n").expect("write");
    let (code, _, err) = run(&["--robot", s(&edited), "eval", "--policy", s(&blob), "--episodes", "1"]);
    assert!(code == 2 && err.contains("SHA-256"), "an edited robot file is another robot: {err}");
}

/// Every file an MJCF file makes MuJoCo read — its `<include>`s and its assets' files — is
/// checked before MuJoCo opens any: an include or a mesh that is a FIFO (which would hang the
/// load) and an include over the size cap are refused with exit 2, naming the file, in seconds.
#[test]
fn files_an_mjcf_makes_mujoco_read_are_checked_before_it_reads_them() {
    let dir = tmp("mjcf-files");
    let robot = |name: &str, xml: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(d.join("meshes")).expect("dir");
        std::fs::write(d.join("model.xml"), xml).expect("write");
        let file = d.join("robot.toml");
        let text = format!(
            "format = \"gnrel-robot/1\"\n[robot]\nname = \"Files-{name}\"\nmjcf = \"model.xml\"\n[task]\ntemplate = \"locomotion\"\n\
             frame_skip = 1\nepisode_steps = 10\nforward_reward = {{ weight = 1.0, velocity_of = \"body:b\" }}\n\
             ctrl_cost = {{ weight = 0.0 }}\nreset_noise = {{ scale = 0.0, qpos = \"uniform\", qvel = \"uniform\" }}\n\
             [observation]\nexclude_qpos = 0\n"
        );
        std::fs::write(&file, text).expect("write");
        (d, file)
    };
    let body = r#"<worldbody><body name="b" pos="0 0 1"><joint name="j" axis="0 1 0"/><geom size="0.1"/></body></worldbody>
        <actuator><motor joint="j" ctrlrange="-1 1"/></actuator>"#;
    let mkfifo = |p: &Path| assert!(std::process::Command::new("mkfifo").arg(p).status().expect("mkfifo").success());
    let (inc, inc_file) = robot("include-fifo", &format!("<mujoco><include file=\"part.xml\"/>{body}</mujoco>"));
    mkfifo(&inc.join("part.xml"));
    let (mesh, mesh_file) = robot(
        "mesh-fifo",
        &format!("<mujoco><compiler meshdir=\"meshes\"/><asset><mesh name=\"m\" file=\"m.stl\"/></asset>{body}</mujoco>"),
    );
    mkfifo(&mesh.join("meshes/m.stl"));
    let (big, big_file) = robot("include-huge", &format!("<mujoco><include file=\"part.xml\"/>{body}</mujoco>"));
    std::fs::File::create(big.join("part.xml")).expect("create").set_len((64 << 20) + 1).expect("sparse");
    for (file, what, why) in [
        (&inc_file, "included file", "not a regular file"),
        (&mesh_file, "mesh", "not a regular file"),
        (&big_file, "included file", "more than the 67108864"),
    ] {
        let mut child = gnrel()
            .args(["--robot", s(file), "graph"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        let start = std::time::Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break status;
            }
            if start.elapsed() > std::time::Duration::from_secs(60) {
                let _ = child.kill();
                panic!("{}: still loading after 60 s (reading a FIFO?)", file.display());
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().expect("stderr"), &mut err).expect("stderr");
        assert_eq!(status.code(), Some(2), "{err}");
        assert!(err.contains("robot.mjcf") && err.contains(what) && err.contains(why), "{err}");
    }
}
