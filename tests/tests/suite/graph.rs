//! Robot graphs of every gymnasium v5 locomotion robot gnrel supports.
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::graph::{ObsSource, Slot};
use gnrel_models::robot::BuiltIn;

/// Structural facts that hold for every robot: every observation index has exactly one
/// component and one graph slot, slots are unique, components partition the observation.
fn check_invariants(g: &RobotGraph) {
    assert_eq!(g.edges.len(), g.nodes.len() - 1);
    assert_eq!(g.components.len(), g.nodes.len() - 1);
    for (e, edge) in g.edges.iter().enumerate() {
        assert_eq!(edge.receiver, e + 1, "edge e leads to body e + 1");
        assert!(edge.sender < edge.receiver);
    }
    let mut seen = std::collections::HashSet::new();
    for f in &g.obs {
        assert!(seen.insert(f.slot), "slot {:?} used twice", f.slot);
        match f.slot {
            Slot::Edge { edge, slot } => {
                assert!(slot < g.edge_width);
                assert_eq!(edge, f.component, "an edge's features belong to its child's component");
            }
            Slot::Node { node, slot } => {
                assert!(slot < g.node_width);
                assert_eq!(node, f.component + 1);
            }
        }
    }
    let mut all: Vec<usize> = g.components.iter().flat_map(|c| c.obs.iter().copied()).collect();
    all.sort_unstable();
    assert_eq!(all, (0..g.obs.len()).collect::<Vec<_>>(), "components partition the observation");
    for a in &g.actions {
        let c = &g.components[a.component];
        assert!(g.edges[a.component].joints.iter().any(|j| j.name == a.joint), "{} drives a joint of {}", a.actuator, c.name);
    }
}

fn names(g: &RobotGraph) -> Vec<&str> {
    g.components.iter().map(|c| c.name.as_str()).collect()
}

#[test]
fn half_cheetah_graph() {
    let g = RobotGraph::for_robot(&BuiltIn::HalfCheetah.robot()).expect("graph");
    check_invariants(&g);
    assert_eq!(names(&g), ["torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"]);
    assert_eq!((g.obs.len(), g.actions.len(), g.edge_width, g.node_width), (17, 6, 6, 0));
    // torso owns rootz, rooty and the three root velocities; rootx is masked.
    assert_eq!(g.components[0].obs, [0, 1, 8, 9, 10]);
    assert_eq!(g.obs[0].slot, Slot::Edge { edge: 0, slot: 1 });
    let parents: Vec<usize> = g.edges.iter().map(|e| e.sender).collect();
    assert_eq!(parents, [0, 1, 2, 3, 1, 5, 6]);
    let joints: Vec<&str> = g.actions.iter().map(|a| a.joint.as_str()).collect();
    assert_eq!(joints, ["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"]);
}

#[test]
fn walker2d_graph() {
    let g = RobotGraph::for_robot(&BuiltIn::Walker2d.robot()).expect("graph");
    check_invariants(&g);
    assert_eq!(names(&g), ["torso", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"]);
    assert_eq!((g.obs.len(), g.actions.len()), (17, 6));
    let actuators: Vec<&str> = g.actions.iter().map(|a| a.actuator.as_str()).collect();
    assert_eq!(actuators, ["thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint", "foot_left_joint"]);
    assert!(g.actions.iter().all(|a| a.gear == 100.0));
}

#[test]
fn hopper_graph() {
    let g = RobotGraph::for_robot(&BuiltIn::Hopper.robot()).expect("graph");
    check_invariants(&g);
    assert_eq!(names(&g), ["torso", "thigh", "leg", "foot"]);
    assert_eq!((g.obs.len(), g.actions.len()), (11, 3));
}

#[test]
fn ant_graph_has_free_joint_welds_and_contact_forces() {
    let g = RobotGraph::for_robot(&BuiltIn::Ant.robot()).expect("graph");
    check_invariants(&g);
    assert_eq!(g.obs.len(), 105, "Ant-v5: 13 qpos + 14 qvel + 78 cfrc_ext");
    assert_eq!((g.edge_qpos_slots, g.edge_width, g.node_width), (7, 13, 6));
    // The torso's free joint: x, y masked, z + quaternion observed, 6 velocities.
    assert_eq!(g.components[0].obs.len(), 5 + 6 + 6);
    let welded: Vec<&str> = g.edges.iter().filter(|e| e.welded()).map(|e| g.nodes[e.receiver].name.as_str()).collect();
    assert_eq!(welded, ["front_left_leg", "front_right_leg", "back_leg", "right_back_leg"]);
    // Actuator 0 drives hip_4 (the MJCF's actuator order is not the joint order).
    assert_eq!(g.actions[0].joint, "hip_4");
    assert_eq!(g.components[g.actions[0].component].name, "aux_4");
    assert!(matches!(g.obs[27].source, ObsSource::CfrcExt { body: 1, k: 0 }));
}

#[test]
fn observation_map_matches_the_simulation_state() {
    for robot in [BuiltIn::HalfCheetah.robot(), BuiltIn::Walker2d.robot(), BuiltIn::Hopper.robot(), BuiltIn::FetchReach.robot()] {
        let mut env = Env::new(&robot, 3).expect("env");
        env.reset();
        // A state that moves: a few steps of a fixed action.
        let mut obs = Vec::new();
        for t in 0..3 {
            obs = env.step(&vec![0.3 - 0.2 * t as f64; env.action_dim()]).expect("step").obs;
        }
        let g = env.graph().clone();
        let start_grip = gnrel_models::env::fetch::Arm::load(true).map(|a| a.initial_grip).ok();
        for (i, f) in g.obs.iter().enumerate() {
            let want = match f.source {
                ObsSource::Qpos(a) => env.qpos()[a],
                ObsSource::Qvel(a) => env.qvel()[a].clamp(-10.0, 10.0),
                ObsSource::CfrcExt { .. } | ObsSource::Sensor { .. } => unreachable!("no contact forces or sensors in these robots"),
                ObsSource::Goal(k) => env.goal().expect("goal")[k] - start_grip.expect("arm")[k],
            };
            assert_eq!(obs[i], want, "{} obs[{i}] = {}", robot.id(), f.label);
        }
        // Scattering into graph features and reading back each slot gives the observation.
        let (mut ef, mut nf) = (Vec::new(), Vec::new());
        g.scatter(&obs, &mut ef, &mut nf);
        let nonzero_slots = ef.iter().chain(&nf).filter(|x| **x != 0.0).count();
        assert_eq!(nonzero_slots, obs.iter().filter(|x| **x != 0.0).count(), "padding and masked slots stay zero");
        for (i, f) in g.obs.iter().enumerate() {
            match f.slot {
                Slot::Edge { edge, slot } => assert_eq!(ef[edge * g.edge_width + slot], obs[i]),
                Slot::Node { node, slot } => assert_eq!(nf[node * g.node_width + slot], obs[i]),
            }
        }
    }
}

#[test]
fn fetch_arm_graph_has_the_seven_joints_and_the_goal() {
    let g = RobotGraph::for_robot(&BuiltIn::FetchReach.robot()).expect("graph");
    // Every body is a node (cameras, table and mocap included), every link an edge.
    assert_eq!((g.nodes.len(), g.edges.len()), (32, 31));
    // The base's three slides make the widest edge: 3 qpos + 3 qvel slots.
    assert_eq!((g.edge_qpos_slots, g.edge_width, g.node_width), (3, 6, 3));
    let names: Vec<&str> = g.components.iter().map(|c| c.name.as_str()).collect();
    let arm = ["shoulder_pan", "shoulder_lift", "upperarm_roll", "elbow_flex", "forearm_roll", "wrist_flex", "wrist_roll"];
    let want: Vec<String> = arm.iter().map(|j| format!("robot0:{j}_link")).chain(["goal".to_owned()]).collect();
    assert_eq!(names, want);
    // Each arm component owns its joint's position and velocity; the goal its three coordinates.
    for (c, comp) in g.components.iter().enumerate().take(7) {
        assert_eq!(comp.obs, [c, 7 + c], "{}", comp.name);
    }
    assert_eq!(g.components[7].obs, [14, 15, 16]);
    assert_eq!(g.components[7].node, 0, "the goal is the world node's features");
    assert!(g.obs[14..].iter().all(|f| matches!(f.slot, Slot::Node { node: 0, .. })));
    // One servoed action per arm joint, on that joint's component, in observation order.
    assert_eq!(g.actions.len(), 7);
    for (i, a) in g.actions.iter().enumerate() {
        assert_eq!(a.joint, format!("robot0:{}_joint", arm[i]));
        assert_eq!(a.component, i);
        assert_eq!(a.ctrl_range, [-1.0, 1.0]);
    }
    // Unobserved joints (base slides, torso lift, head, fingers) keep masked slots: the edges
    // that carry an observation are exactly the seven arm links.
    let mut observed: Vec<usize> =
        g.obs.iter().filter_map(|f| if let Slot::Edge { edge, .. } = f.slot { Some(edge) } else { None }).collect();
    observed.sort_unstable();
    observed.dedup();
    assert_eq!(observed.len(), 7);
}
