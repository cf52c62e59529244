//! Robot graphs of every gymnasium v5 locomotion robot gnrel supports.
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::graph::{ObsSource, Slot};
use gnrel_models::robot::Robot;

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
    let g = RobotGraph::for_robot(Robot::HalfCheetah).expect("graph");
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
    let g = RobotGraph::for_robot(Robot::Walker2d).expect("graph");
    check_invariants(&g);
    assert_eq!(names(&g), ["torso", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"]);
    assert_eq!((g.obs.len(), g.actions.len()), (17, 6));
    let actuators: Vec<&str> = g.actions.iter().map(|a| a.actuator.as_str()).collect();
    assert_eq!(actuators, ["thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint", "foot_left_joint"]);
    assert!(g.actions.iter().all(|a| a.gear == 100.0));
}

#[test]
fn hopper_graph() {
    let g = RobotGraph::for_robot(Robot::Hopper).expect("graph");
    check_invariants(&g);
    assert_eq!(names(&g), ["torso", "thigh", "leg", "foot"]);
    assert_eq!((g.obs.len(), g.actions.len()), (11, 3));
}

#[test]
fn ant_graph_has_free_joint_welds_and_contact_forces() {
    let g = RobotGraph::for_robot(Robot::Ant).expect("graph");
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
    for robot in [Robot::HalfCheetah, Robot::Walker2d, Robot::Hopper] {
        let mut env = Env::new(robot, 3).expect("env");
        let obs = env.reset();
        let g = env.graph().clone();
        for (i, f) in g.obs.iter().enumerate() {
            let want = match f.source {
                ObsSource::Qpos(a) => env.qpos()[a],
                ObsSource::Qvel(a) => env.qvel()[a].clamp(-10.0, 10.0),
                ObsSource::CfrcExt { .. } => unreachable!("no contact forces in planar robots"),
            };
            assert_eq!(obs[i], want, "{} obs[{i}] = {}", robot.id(), f.label);
        }
        // Scattering into graph features and reading back each slot gives the observation.
        let (mut ef, mut nf) = (Vec::new(), Vec::new());
        g.scatter(&obs, &mut ef, &mut nf);
        let nonzero_slots = ef.iter().filter(|x| **x != 0.0).count();
        assert_eq!(nonzero_slots, obs.iter().filter(|x| **x != 0.0).count(), "padding and masked slots stay zero");
        for (i, f) in g.obs.iter().enumerate() {
            if let Slot::Edge { edge, slot } = f.slot {
                assert_eq!(ef[edge * g.edge_width + slot], obs[i]);
            }
        }
    }
}
