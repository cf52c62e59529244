//! Sensor and actuator fault injection by component name.
use gnrel_models::env::Env;
use gnrel_models::fault::{self, Fault, FaultyEnv};
use gnrel_models::robot::Robot;

#[test]
fn sensor_fault_zeros_exactly_that_components_features() {
    let env = Env::new(Robot::HalfCheetah, 1).expect("env");
    let g = env.graph().clone();
    let fault = fault::parse("sensor:bthigh", &g).expect("fault");
    assert_eq!(fault, Fault::Sensor(1));
    let mut clean = Env::new(Robot::HalfCheetah, 1).expect("env");
    let mut faulty = FaultyEnv::new(env, Some(fault));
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
    let env = Env::new(Robot::Walker2d, 2).expect("env");
    let fault = fault::parse("actuator:leg_left_joint", env.graph()).expect("fault");
    assert_eq!(fault, Fault::Actuator(4));
    let mut faulty = FaultyEnv::new(env, Some(fault));
    let mut reference = Env::new(Robot::Walker2d, 2).expect("env");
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
    let env = Env::new(Robot::HalfCheetah, 0).expect("env");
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
    for robot in [Robot::HalfCheetah, Robot::Walker2d] {
        let bytes = std::fs::read(gnrel_tests::shipped(robot)).expect("shipped blob");
        let policy = gnrel_models::controllers::HostPolicy::parse(&bytes).expect("parse");
        let g = gnrel_models::RobotGraph::for_robot(robot).expect("graph");
        for c in &g.components {
            let host = fault::parse(&format!("sensor:{}", c.name), &g).expect("host");
            assert_eq!(policy.sensor_fault(&c.name), Ok(host));
            assert_eq!(fault::describe(host, &g), format!("sensor:{}", c.name));
        }
        for a in &g.actions {
            let host = fault::parse(&format!("actuator:{}", a.actuator), &g).expect("host");
            assert_eq!(policy.actuator_fault(&a.actuator), Ok(host));
            assert_eq!(policy.actuator_fault(&a.joint), Ok(host));
        }
        let unknown = Err(gnrel_runtime::RunError::UnknownName { what: "component" });
        assert_eq!(policy.sensor_fault("tail"), unknown);
    }
}
