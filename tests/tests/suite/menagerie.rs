//! MuJoCo Menagerie's robots through robot files: keyframe resets, actions centred on the
//! keyframe, health from a body's height and uprightness, and the actuator faults of position
//! servos measured in MuJoCo to do what docs/faults.md says (a locked joint does not move, a
//! limp servo gives no force, a weak one the given share of it).
use gnrel_models::env::{ActuatorFault, Env};
use gnrel_models::fault::{self, FaultyEnv, Injection, Mode};
use gnrel_models::graph::ActuatorKind;
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_runtime::Fault;

const GO1_HOME: &str = "examples/robots/menagerie/go1-home.toml";

fn go1_home() -> Robot {
    gnrel_tests::robot_file(GO1_HOME)
}

/// The home keyframe of Menagerie's go1.xml: trunk at 0.27 m, hips 0, thighs 0.9, knees −1.8.
const HOME: [f64; 12] = [0.0, 0.9, -1.8, 0.0, 0.9, -1.8, 0.0, 0.9, -1.8, 0.0, 0.9, -1.8];

#[test]
fn go1_servos_are_position_servos_with_actions_around_home() {
    let env = Env::new(&go1_home(), 0).expect("env");
    let g = env.graph();
    assert_eq!(g.actions.len(), 12);
    for (a, home) in g.actions.iter().zip(HOME) {
        assert_eq!(a.kind, ActuatorKind::Position, "{}", a.actuator);
        // Each action spans home ± 0.6 rad (within the control range): its middle is home.
        let [lo, hi] = a.ctrl_range;
        assert!((0.5 * (lo + hi) - home).abs() < 1e-12 && (hi - lo - 1.2).abs() < 1e-12, "{}: {lo}..{hi}", a.actuator);
    }
    // The gymnasium-equal file keeps gymnasium's action space: the control ranges themselves.
    let plain = Env::new(&gnrel_tests::robot_file("examples/robots/menagerie/go1.toml"), 0).expect("env");
    assert_eq!(plain.graph().actions[2].ctrl_range, [-2.818, -0.888]);
}

#[test]
fn a_keyframe_reset_starts_at_home_within_the_noise() {
    let mut env = Env::new(&go1_home(), 3).expect("env");
    for _ in 0..5 {
        env.reset();
        let q = env.qpos();
        assert!((q[2] - 0.27).abs() <= 0.05 + 1e-12, "trunk height {}", q[2]);
        for (j, home) in HOME.iter().enumerate() {
            assert!((q[7 + j] - home).abs() <= 0.05 + 1e-12, "joint {j}: {} vs home {home}", q[7 + j]);
        }
    }
    // Standing still with the home targets, the robot stays up for a second (no fall).
    env.reset();
    for t in 0..20 {
        let step = env.step(&HOME).expect("step");
        assert!(!step.terminated, "fell at step {t} holding its home pose");
    }
}

#[test]
fn tipping_over_is_a_fall() {
    let mut env = Env::new(&go1_home(), 0).expect("env");
    env.reset();
    let (mut qpos, qvel) = (env.qpos().to_vec(), env.qvel().to_vec());
    // Rolled 90° about x (the trunk on its side) at a healthy height: upright:trunk is 0.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    qpos[3..7].copy_from_slice(&[h, h, 0.0, 0.0]);
    qpos[2] = 0.3;
    env.reset_to(&qpos, &qvel).expect("state");
    assert!(env.step(&HOME).expect("step").terminated, "a trunk on its side is a fall");
}

fn knee(env: &Env) -> (usize, usize, usize) {
    let a = env.graph().actuator("FR_calf").expect("FR_calf");
    let (qpos, dof) = env.graph().actions[a].joint_adr;
    (a, qpos, dof)
}

#[test]
fn a_locked_joint_does_not_move() {
    let env = Env::new(&go1_home(), 1).expect("env");
    let (a, qa, dof) = knee(&env);
    let inj = fault::parse("actuator:FR_calf:locked@5", env.graph()).expect("parse");
    assert_eq!(inj, Injection { fault: Fault::Actuator(a), mode: Mode::Locked, onset: 5 });
    let mut env = FaultyEnv::new(env, Some(inj), None).expect("faulty");
    env.reset();
    let mut at = None;
    for t in 0..60 {
        // A swinging command: the other joints move, the locked knee must not.
        let cmd: Vec<f64> = HOME.iter().map(|h| h + 0.4 * (0.3 * t as f64).sin()).collect();
        env.step(&cmd).expect("step");
        let (q, v) = (env.inner().qpos()[qa], env.inner().qvel()[dof]);
        if t >= 5 {
            let held = *at.get_or_insert(q);
            assert_eq!(q, held, "the locked knee moved at step {t}");
            assert_eq!(v, 0.0, "the locked knee has velocity at step {t}");
        }
    }
    assert!(matches!(env.inner().actuator_fault(), Some(ActuatorFault::Locked { .. })));
}

/// After a physics step, the joint force MuJoCo's actuator gave (`qfrc_actuator`) and the force
/// the fault applied (`qfrc_applied`) on the servo's dof: a limp servo's sum is 0, a weak one's
/// k × MuJoCo's.
fn net_force(mode: &str, k: f64) {
    let env = Env::new(&go1_home(), 2).expect("env");
    let (_, _, dof) = knee(&env);
    let inj = fault::parse(&format!("actuator:FR_calf:{mode}"), env.graph()).expect("parse");
    let mut env = FaultyEnv::new(env, Some(inj), None).expect("faulty");
    env.reset();
    let mut seen = 0;
    for t in 0..40 {
        let cmd: Vec<f64> = HOME.iter().map(|h| h + 0.5 * (0.4 * t as f64).cos()).collect();
        env.step(&cmd).expect("step");
        let (actuator, applied) = env.inner().joint_forces(dof);
        if actuator.abs() > 1e-3 {
            seen += 1;
        }
        let net = actuator + applied;
        assert!((net - k * actuator).abs() <= 1e-9 * (1.0 + actuator.abs()), "{mode} step {t}: MuJoCo {actuator}, applied {applied}");
    }
    assert!(seen > 20, "the servo must be working against something ({seen} steps)");
}

#[test]
fn a_limp_servo_gives_no_force() {
    net_force("limp", 0.0);
}

#[test]
fn a_weak_servo_gives_its_share_of_the_force() {
    net_force("weak=0.25", 0.25);
}

#[test]
fn servo_faults_are_named_in_physical_terms() {
    let env = Env::new(&go1_home(), 0).expect("env");
    let g = env.graph();
    // blocked is a motor's mode: a servo's control of 0 is a target angle, not a fault.
    let e = fault::parse("actuator:FR_calf:blocked", g).expect_err("refused").to_string();
    assert!(e.contains("FR_calf is a position servo") && e.contains("limp"), "{e}");
    // Without a mode, a servo's fault is the thesis's lost actuator in its terms: limp.
    assert_eq!(fault::parse("actuator:FR_calf", g).expect("parse").mode, Mode::Limp);
    // A sweep of a servo measures limp and locked, weak at three strengths and stuck.
    let modes: Vec<String> = Injection::sweep(Fault::Actuator(0), g).iter().map(Injection::mode_name).collect();
    assert_eq!(modes, ["limp", "locked", "weak=0.25", "weak=0.5", "weak=0.75", "stuck"]);
    // A motor's sweep is as it always was.
    let cheetah = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env");
    let modes: Vec<String> = Injection::sweep(Fault::Actuator(0), cheetah.graph()).iter().map(Injection::mode_name).collect();
    assert_eq!(modes, ["blocked", "weak=0.25", "weak=0.5", "weak=0.75", "stuck"]);
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = gnrel_tests::gnrel().current_dir(gnrel_tests::repo_path("")).args(args).output().expect("run gnrel");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Every command on a Menagerie robot file, from the command line: graph, trace, a short train,
/// export, explain, faults (a servo's sweep: limp, locked, weak, stuck), detect, calibrate
/// (table and detector) and demo with a locked joint, on the file with its episodes cut to
/// `steps` (so that the sweeps take seconds). `better_than_random`: whether the 300-step policy
/// returns more than the random one on its sweep (else its table is refused).
fn every_command(file: &str, steps: usize, actuator: &str, modes: &[&str], name: &str, better_than_random: bool) {
    let dir = std::env::temp_dir().join(format!("gnrel-menagerie-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("tmp");
    let p = |x: &str| dir.join(x).display().to_string();
    let text = std::fs::read_to_string(gnrel_tests::repo_path(file)).expect("robot file");
    let short = text
        .replace("episode_steps = 1000", &format!("episode_steps = {steps}"))
        .replace("episode_steps = 100\n", &format!("episode_steps = {steps}\n"));
    let short = short.replacen("name = \"", "name = \"short-", 1).replacen("alias = \"", "alias = \"short-", 1);
    assert_ne!(short, text);
    let file = p("robot.toml");
    std::fs::write(&file, short).expect("write");
    let file = file.as_str();
    let ok = |args: &[&str]| {
        let (code, out, err) = run(args);
        assert_eq!(code, 0, "{args:?}: {err}");
        out
    };
    let out = ok(&["--robot", file, "graph"]);
    assert!(["position servo", "general actuator", "motor"].iter().any(|k| out.contains(k)), "{out}");
    assert_eq!(ok(&["--robot", file, "trace", "--policy", "random", "--steps", "30"]).lines().count(), 30);
    let run_dir = p("run");
    ok(&[
        "--robot",
        file,
        "train",
        "--arch",
        "gn",
        "--width",
        "8",
        "--critic-hidden",
        "32,32",
        "--batch-size",
        "32",
        "--learning-starts",
        "100",
        "--buffer-size",
        "2000",
        "--eval-every",
        "0",
        "--final-eval-episodes",
        "1",
        "--log-every",
        "100",
        "--steps",
        "300",
        "--seed",
        "1",
        "--out",
        &run_dir,
    ]);
    let blob = p("policy.gnrl");
    ok(&["export", &run_dir, "--out", &blob]);
    ok(&["--robot", file, "explain", "--policy", &blob, "--episodes", "1", "--out", &p("explain")]);
    let faults = ok(&["--robot", file, "faults", "--policy", &blob, "--episodes", "1", "--out", &p("faults")]);
    assert!(faults.contains("faults ×"), "{faults}");
    let report = std::fs::read_to_string(dir.join("faults/faults.json")).expect("faults.json");
    for mode in modes {
        assert!(report.contains(&format!("\"actuator:{actuator}:{mode}\"")), "{name}: the sweep has no {actuator}:{mode} fault");
    }
    ok(&["--robot", file, "detect", "--policy", &blob, "--episodes", "1", "--shifts", "none", "--out", &p("detect")]);
    let tabled = p("tabled.gnrl");
    let calibrate = ["--robot", file, "calibrate", "--policy", &blob, "--table", &p("faults/faults.json"), "--detector", "--out", &tabled];
    if !better_than_random {
        // A policy no better than the random one has no loss scale, so no table: refused,
        // nothing written; its detector alone is calibrated.
        let (code, _, err) = run(&calibrate);
        assert!(code == 2 && err.contains("not above the random policy's"), "{name}: {code} {err}");
        assert!(!std::path::Path::new(&tabled).exists());
        ok(&["--robot", file, "calibrate", "--policy", &blob, "--detector", "--out", &tabled]);
    } else {
        ok(&calibrate);
    }
    let demo = ok(&[
        "--robot",
        file,
        "demo",
        "--policy",
        &tabled,
        "--steps",
        &steps.to_string(),
        "--fault",
        &format!("actuator:{actuator}:locked@20"),
        "--heatmap",
        &p("heatmap.png"),
    ]);
    assert!(demo.contains(&format!("fault actuator:{actuator}:locked@20 starts")), "{demo}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn go1_runs_every_command() {
    every_command(GO1_HOME, 60, "FR_calf", &["limp", "locked"], "go1", true);
}

/// Unitree H1: 19 torque motors on a free pelvis, from its home keyframe (a motor is swept
/// blocked — written bare, `actuator:NAME` — weak and stuck: docs/faults.md, "Actuator kinds";
/// the demo locks its knee).
#[test]
fn h1_runs_every_command() {
    every_command("examples/robots/menagerie/h1.toml", 40, "left_knee", &["weak=0.5", "stuck"], "h1", false);
}

#[test]
fn panda_runs_every_command() {
    every_command("examples/robots/menagerie/panda.toml", 40, "actuator4", &["limp", "locked"], "panda", false);
}

/// An actuator held at a fixed control is no action element: the Panda with its gripper held
/// open (`actions.fixed`) has the seven arm joints' actions, the gripper's control stays 255.
#[test]
fn a_fixed_actuator_is_held_out_of_the_policy() {
    let dir = std::env::temp_dir().join(format!("gnrel-menagerie-fixed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let text = std::fs::read_to_string(gnrel_tests::repo_path("examples/robots/menagerie/panda.toml")).expect("panda.toml");
    let text = text
        .replace("name = \"Panda-reach\"", "name = \"Panda-fixed-gripper\"")
        .replace("alias = \"panda\"", "alias = \"panda-fixed\"")
        .replace("half_range = 0.5", "half_range = 0.5\nfixed = { actuator8 = 255.0 }");
    let file = dir.join("panda-fixed.toml");
    std::fs::write(&file, text).expect("write");
    let robot = Robot::load(&file).expect("loads");
    let mut env = Env::new(&robot, 0).expect("env");
    assert_eq!(env.action_dim(), 7);
    assert!(env.graph().actions.iter().all(|a| a.actuator != "actuator8"));
    env.reset();
    for _ in 0..5 {
        let action: Vec<f64> = env.graph().actions.iter().map(|a| 0.5 * (a.ctrl_range[0] + a.ctrl_range[1])).collect();
        let step = env.step(&action).expect("step");
        assert!(step.success.is_some() && step.x_velocity.is_none(), "a reach step");
        assert_eq!(env.ctrl()[7], 255.0);
    }
    // A fixed actuator the model does not have is refused naming the key.
    std::fs::write(
        dir.join("bad.toml"),
        std::fs::read_to_string(&file)
            .expect("read")
            .replace("actuator8 = 255.0", "gripper = 1.0")
            .replace("Panda-fixed-gripper", "Panda-bad")
            .replace("panda-fixed", "panda-bad"),
    )
    .expect("write");
    let e = Robot::load(&dir.join("bad.toml")).expect_err("refused").to_string();
    assert!(e.contains("actions.fixed.gripper") && e.contains("no actuator 'gripper'"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Observation elements left out by label: Go1 without its trunk's x and y (where it is says
/// nothing about how to walk) observes 113 elements, the other 113 as before, in order.
#[test]
fn observation_elements_are_excluded_by_label() {
    let dir = std::env::temp_dir().join(format!("gnrel-menagerie-exclude-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let text = std::fs::read_to_string(gnrel_tests::repo_path(GO1_HOME)).expect("go1-home.toml");
    let text = text.replace("name = \"Go1-home\"", "name = \"Go1-no-xy\"").replace("alias = \"go1-home\"", "alias = \"go1-no-xy\"");
    let file = dir.join("go1-no-xy.toml");
    std::fs::write(&file, text.replace("exclude_qpos = 0", "exclude_qpos = 0\nexclude = [\"trunk/joint0:x\", \"trunk/joint0:y\"]"))
        .expect("write");
    let (mut all, mut some) = (Env::new(&go1_home(), 4).expect("env"), Env::new(&Robot::load(&file).expect("loads"), 4).expect("env"));
    assert_eq!((all.obs_dim(), some.obs_dim()), (115, 113));
    assert!(some.graph().obs.iter().all(|f| f.label != "trunk/joint0:x" && f.label != "trunk/joint0:y"));
    let (a, b) = (all.reset(), some.reset());
    assert_eq!(&a[2..], &b[..]);
    let s = some.step(&HOME).expect("step");
    assert_eq!(&all.step(&HOME).expect("step").obs[2..], &s.obs[..]);
    // A label the robot does not have is refused naming the key.
    std::fs::write(
        dir.join("bad.toml"),
        std::fs::read_to_string(&file)
            .expect("read")
            .replace("joint0:y", "joint9:q")
            .replace("Go1-no-xy", "Go1-bad")
            .replace("go1-no-xy", "go1-bad"),
    )
    .expect("write");
    let e = Robot::load(&dir.join("bad.toml")).expect_err("refused").to_string();
    assert!(e.contains("observation.exclude") && e.contains("trunk/joint9:q"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Contact termination: a body listed in `healthy.ground_contact` that touches the floor makes
/// the robot unhealthy. Go1 standing at home has its feet (geoms of the calves) on the floor and
/// its trunk off it: listing a calf ends the first step, listing the trunk does not; a body the
/// model lacks is refused naming the key.
#[test]
fn a_body_on_the_ground_ends_the_episode() {
    let dir = std::env::temp_dir().join(format!("gnrel-menagerie-contact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let text = std::fs::read_to_string(gnrel_tests::repo_path(GO1_HOME)).expect("go1-home.toml");
    let with = |name: &str, bodies: &str| {
        let file = dir.join(format!("{name}.toml"));
        let t = text
            .replace("name = \"Go1-home\"", &format!("name = \"{name}\""))
            .replace("alias = \"go1-home\"", &format!("alias = \"{name}\""))
            .replace("finite = true\n", &format!("finite = true\nground_contact = [{bodies}]\n"));
        std::fs::write(&file, t).expect("write");
        file
    };
    let steps_to_end = |file: &std::path::Path| {
        let mut env = Env::new(&Robot::load(file).expect("loads"), 5).expect("env");
        env.reset();
        (1..=20).find(|_| env.step(&HOME).expect("step").terminated)
    };
    assert_eq!(steps_to_end(&with("go1-calf", "\"FR_calf\"")), Some(1), "a foot is on the floor");
    assert_eq!(steps_to_end(&with("go1-trunk", "\"trunk\"")), None, "the trunk stays off the floor");
    let e = Robot::load(&with("go1-bad", "\"tail\"")).expect_err("refused").to_string();
    assert!(e.contains("task.healthy.ground_contact[0]") && e.contains("tail"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
