//! Sensor and actuator fault injection by component name.
use gnrel_models::env::Env;
use gnrel_models::fault::{self, Fault, FaultyEnv, Injection, Mode};
use gnrel_models::robot::BuiltIn;

#[test]
fn sensor_fault_zeros_exactly_that_components_features() {
    let env = Env::new(&BuiltIn::HalfCheetah.robot(), 1).expect("env");
    let g = env.graph().clone();
    let fault = fault::parse("sensor:bthigh", &g).expect("fault");
    assert_eq!(fault, Injection::zero(Fault::Sensor(1)));
    let mut clean = Env::new(&BuiltIn::HalfCheetah.robot(), 1).expect("env");
    let mut faulty = FaultyEnv::new(env, Some(fault), None).expect("faulty env");
    let (o_clean, o_faulty) = (clean.reset(), faulty.reset());
    let action = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2];
    for (i, (a, b)) in o_clean.iter().zip(&o_faulty).enumerate() {
        if g.components[1].obs.contains(&i) { assert_eq!(*b, 0.0) } else { assert_eq!(a, b) }
    }
    // The dynamics are untouched: the true state evolves exactly as without the fault.
    let s_clean = clean.step(&action).expect("step");
    let (s_faulty, applied) = faulty.step(&action).expect("step");
    assert_eq!(applied, action);
    assert_eq!(clean.qpos(), faulty.inner().qpos());
    assert_eq!(s_clean.reward, s_faulty.reward);
    assert_eq!(s_faulty.obs[2], 0.0);
    assert_eq!(s_faulty.obs[11], 0.0);
}

#[test]
fn actuator_fault_blocks_that_control() {
    let env = Env::new(&BuiltIn::Walker2d.robot(), 2).expect("env");
    let fault = fault::parse("actuator:leg_left_joint", env.graph()).expect("fault");
    assert_eq!(fault, Injection::zero(Fault::Actuator(4)));
    let mut faulty = FaultyEnv::new(env, Some(fault), None).expect("faulty env");
    let mut reference = Env::new(&BuiltIn::Walker2d.robot(), 2).expect("env");
    faulty.reset();
    reference.reset();
    let action = [0.5; 6];
    let (s, applied) = faulty.step(&action).expect("step");
    assert_eq!(applied, [0.5, 0.5, 0.5, 0.5, 0.0, 0.5]);
    let r = reference.step(&applied).expect("step");
    assert_eq!(s.obs, r.obs, "the faulty env applies exactly the blocked control");
    assert_eq!(s.reward, r.reward);
}

#[test]
fn unknown_names_list_the_valid_ones() {
    let env = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env");
    let e = fault::parse("sensor:tail", env.graph()).expect_err("must be refused").to_string();
    assert!(e.contains("tail") && e.contains("torso, bthigh"), "{e}");
    let e = fault::parse("actuator:tail", env.graph()).expect_err("must be refused").to_string();
    assert!(e.contains("valid actuators: bthigh"), "{e}");
    let e = fault::parse("motor:bthigh", env.graph()).expect_err("must be refused").to_string();
    assert!(e.contains("sensor:COMPONENT or actuator:ACTUATOR"), "{e}");
}

/// One fault vocabulary: a robot's runtime resolves a fault by name to the same value the
/// host injects, for every component and every actuator (and joint) name of every shipped robot.
#[test]
fn runtime_resolves_fault_names_as_the_host_parses_them() {
    for robot in [BuiltIn::HalfCheetah.robot(), BuiltIn::Walker2d.robot(), BuiltIn::FetchReach.robot()] {
        let bytes = std::fs::read(gnrel_tests::shipped(robot.clone())).expect("shipped blob");
        let policy = gnrel_runtime::host::HostPolicy::parse(&bytes).expect("parse");
        let g = gnrel_models::RobotGraph::for_robot(&robot).expect("graph");
        for c in &g.components {
            let host = fault::parse(&format!("sensor:{}", c.name), &g).expect("host");
            assert_eq!(policy.sensor_fault(&c.name), Ok(host.fault));
            assert_eq!(fault::describe(host, &g), format!("sensor:{}", c.name));
        }
        for a in &g.actions {
            let host = fault::parse(&format!("actuator:{}", a.actuator), &g).expect("host");
            assert_eq!(policy.actuator_fault(&a.actuator), Ok(host.fault));
            assert_eq!(policy.actuator_fault(&a.joint), Ok(host.fault));
        }
        let unknown = Err(gnrel_runtime::RunError::UnknownName { what: "component" });
        assert_eq!(policy.sensor_fault("tail"), unknown);
    }
}

/// Every fault mode does what docs/faults.md says, and the grammar round-trips.
#[test]
fn fault_modes_of_a_real_robot() {
    let g = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env").graph().clone();
    for spec in [
        "sensor:bthigh",
        "sensor:bthigh:stuck",
        "sensor:bthigh:noisy=0.5",
        "sensor:bthigh:bias=-1",
        "actuator:bthigh",
        "actuator:bthigh:weak=0.25",
        "actuator:bthigh:stuck",
    ] {
        let inj = fault::parse(spec, &g).expect(spec);
        assert_eq!(fault::describe(inj, &g), spec);
    }
    assert_eq!(fault::parse("sensor:bthigh:occluded", &g).expect("alias").mode, Mode::Zero);
    assert_eq!(fault::parse("actuator:bthigh:blocked", &g).expect("alias").mode, Mode::Zero);
    for bad in [
        "sensor:bthigh:weak=0.5",
        "actuator:bthigh:noisy=1",
        "actuator:bthigh:weak=2",
        "sensor:bthigh:noisy=-1",
        "sensor:bthigh:bias=x",
        "sensor:bthigh:melted",
    ] {
        let e = fault::parse(bad, &g).expect_err(bad).to_string();
        assert!(e.contains("invalid fault") && e.contains(":weak=K"), "{bad}: {e}");
    }

    let obs_of = |c: usize| g.components[c].obs.clone();
    let spread: Vec<f64> = (0..g.obs.len()).map(|i| 0.1 + i as f64 * 0.01).collect();
    let action = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2];
    let run = |spec: &str, steps: usize| {
        let inj = fault::parse(spec, &g).expect(spec);
        let mut clean = Env::new(&BuiltIn::HalfCheetah.robot(), 5).expect("env");
        let mut env =
            FaultyEnv::new(Env::new(&BuiltIn::HalfCheetah.robot(), 5).expect("env"), Some(inj), Some(spread.clone())).expect("env");
        let mut rows = vec![(clean.reset(), env.reset(), action.to_vec())];
        for t in 0..steps {
            let a: Vec<f64> = action.iter().map(|x| x * (1.0 + t as f64)).collect();
            let c = clean.step(&a).expect("step");
            let (f, applied) = env.step(&a).expect("step");
            rows.push((c.obs, f.obs, applied));
        }
        rows
    };
    // Stuck sensors hold their onset value; the others are untouched.
    let rows = run("sensor:bthigh:stuck", 5);
    for (clean, faulty, _) in &rows {
        for i in 0..g.obs.len() {
            if obs_of(1).contains(&i) { assert_eq!(faulty[i], rows[0].0[i]) } else { assert_eq!(faulty[i], clean[i]) }
        }
    }
    // Biased sensors: + b · spread, exactly.
    for (clean, faulty, _) in run("sensor:bthigh:bias=-1", 3) {
        for &i in &obs_of(1) {
            assert!((faulty[i] - (clean[i] - spread[i])).abs() < 1e-12);
        }
    }
    // Noisy sensors: zero-mean noise of σ · spread (checked on its empirical moments).
    let rows = run("sensor:bthigh:noisy=2", 400);
    let i = obs_of(1)[0];
    let z: Vec<f64> = rows.iter().map(|(c, f, _)| (f[i] - c[i]) / (2.0 * spread[i])).collect();
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / z.len() as f64;
    assert!(mean.abs() < 0.2 && (var - 1.0).abs() < 0.25, "noise mean {mean}, variance {var}");
    // Weak actuators scale the command; stuck ones hold the first.
    for (_, _, applied) in run("actuator:bthigh:weak=0.25", 3).iter().skip(1) {
        let a0 = applied[0] / 0.25;
        assert!((applied[1] / a0 - action[1] / action[0]).abs() < 1e-12);
    }
    let rows = run("actuator:bthigh:stuck", 4);
    for (_, _, applied) in rows.iter().skip(1) {
        assert_eq!(applied[0], action[0], "holds the first command");
    }
    assert_eq!(rows[3].2[1], action[1] * 3.0, "other actuators follow their commands");
}

/// Names that hold ':' (the Fetch arm's `robot0:…`) parse with and without a mode, and the
/// written form round-trips.
#[test]
fn fault_names_with_colons() {
    let g = Env::new(&BuiltIn::FetchReach.robot(), 0).expect("env").graph().clone();
    for spec in [
        "sensor:robot0:shoulder_pan_link",
        "sensor:robot0:shoulder_pan_link:stuck",
        "sensor:goal:noisy=0.5",
        "actuator:robot0:wrist_roll_joint",
        "actuator:robot0:wrist_roll_joint:weak=0.25",
    ] {
        let inj = fault::parse(spec, &g).expect(spec);
        assert_eq!(fault::describe(inj, &g), spec);
    }
    assert_eq!(fault::parse("sensor:goal", &g).expect("goal").fault, Fault::Sensor(7));
    let e = fault::parse("sensor:robot0:tail:stuck", &g).expect_err("unknown").to_string();
    assert!(e.contains("'robot0:tail'") && e.contains("goal"), "{e}");
    assert!(fault::parse("sensor:robot0:shoulder_pan_link:melted", &g).is_err());
}

#[test]
fn a_fault_in_units_of_the_spread_is_refused_without_one() {
    let g = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env").graph().clone();
    for spec in ["sensor:torso:noisy=0.5", "sensor:torso:bias=1"] {
        let inj = fault::parse(spec, &g).expect(spec);
        let env = || Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env");
        for spread in [None, Some(vec![0.1; g.obs.len() - 1]), Some(vec![f64::NAN; g.obs.len()])] {
            let e = FaultyEnv::new(env(), Some(inj), spread).err().expect("refused").to_string();
            assert!(e.contains(spec) && e.contains("spread"), "{spec}: {e}");
        }
        assert!(FaultyEnv::new(env(), Some(inj), Some(vec![0.1; g.obs.len()])).is_ok());
    }
    // Modes that need no spread ignore its absence.
    let blocked = fault::parse("actuator:bthigh", &g).expect("fault");
    assert!(FaultyEnv::new(Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env"), Some(blocked), None).is_ok());
}

/// A fault with an onset (`@STEP`) leaves every step before it exactly as without the fault
/// and from it on acts as the same fault from the first step would on that step: in every
/// mode, sensors and actuators. Stuck holds the value of the onset step.
#[test]
fn faults_with_an_onset_start_at_their_step_in_every_mode() {
    let g = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env").graph().clone();
    let spread: Vec<f64> = (0..g.obs.len()).map(|i| 0.1 + i as f64 * 0.01).collect();
    let onset = 4;
    let specs = [
        "sensor:bthigh",
        "sensor:bthigh:stuck",
        "sensor:bthigh:noisy=0.5",
        "sensor:bthigh:bias=-1",
        "actuator:bthigh",
        "actuator:bthigh:weak=0.25",
        "actuator:bthigh:stuck",
    ];
    // (observation acted on, control applied) of every step under `inj`, driven by a command
    // that changes every step.
    let run = |inj: Option<Injection>| {
        let mut env = FaultyEnv::new(Env::new(&BuiltIn::HalfCheetah.robot(), 5).expect("env"), inj, Some(spread.clone())).expect("env");
        let mut obs = env.reset();
        let mut rows = Vec::new();
        for t in 0..10 {
            assert_eq!(env.t(), t);
            let a: Vec<f64> = (0..6).map(|j| 0.1 * (1.0 + t as f64) * if j % 2 == 0 { 1.0 } else { -1.0 }).collect();
            let (step, applied) = env.step(&a).expect("step");
            rows.push((obs, applied));
            obs = step.obs;
        }
        rows
    };
    let clean = run(None);
    let bthigh = &g.components[1].obs;
    for spec in specs {
        let late = fault::parse(&format!("{spec}@{onset}"), &g).expect(spec);
        assert_eq!(late.onset, onset);
        assert_eq!(fault::describe(late, &g), format!("{spec}@{onset}"), "round trip");
        assert_eq!(fault::parse(spec, &g).expect(spec).at(onset), late);
        let rows = run(Some(late));
        for t in 0..onset {
            assert_eq!(rows[t], clean[t], "{spec}: step {t} is before the onset");
        }
        let (obs, applied) = (&rows[onset], &rows[onset].1);
        match late.fault {
            Fault::Sensor(_) => {
                assert_eq!(applied, &clean[onset].1, "{spec}: commands reach the actuators before the state diverges");
                for t in onset..10 {
                    let (o, c) = (&rows[t].0, &clean[t].0);
                    for &i in bthigh {
                        let want = match late.mode {
                            Mode::Zero => Some(0.0),
                            Mode::Stuck => Some(rows[onset].0[i]),
                            Mode::Biased(b) if t == onset => Some(c[i] + b * spread[i]),
                            _ => None,
                        };
                        if let Some(w) = want {
                            assert!((o[i] - w).abs() < 1e-12, "{spec}: feature {i} at step {t}: {} vs {w}", o[i]);
                        }
                    }
                }
                if late.mode == Mode::Stuck {
                    assert_eq!(rows[onset].0, clean[onset].0, "stuck holds the onset step's own reading");
                } else {
                    assert_ne!(obs.0, clean[onset].0, "{spec}: the onset step is faulted");
                }
            }
            Fault::Actuator(a) => {
                assert_eq!(rows[onset].0, clean[onset].0, "{spec}: the onset step's observation is clean");
                let want = match late.mode {
                    Mode::Zero => 0.0,
                    Mode::Weak(k) => k * clean[onset].1[a],
                    _ => clean[onset].1[a],
                };
                assert_eq!(applied[a], want, "{spec}");
                if late.mode == Mode::Stuck {
                    assert!(rows[onset..].iter().all(|r| r.1[a] == want), "{spec}: holds the onset step's command");
                }
            }
        }
    }
    // An onset past the episode never acts; malformed onsets are refused.
    assert_eq!(run(Some(fault::parse("actuator:bthigh@500", &g).expect("late"))), clean);
    for bad in ["actuator:bthigh@", "actuator:bthigh@-3", "actuator:bthigh@x", "actuator:bthigh@99999999999", "sensor:bthigh:stuck@1@2"] {
        assert!(fault::parse(bad, &g).is_err(), "{bad}");
    }
}
