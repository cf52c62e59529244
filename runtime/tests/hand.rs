//! Hand-computed values on a tiny graph: world → body, one edge feature, width 1.
//!
//! e¹ = relu(2x + 0.5); v¹₀ = relu(3·Σout e¹) = 3e¹; v¹₁ = relu(Σin e¹) = e¹;
//! u¹ = relu(Σe¹ + Σv¹) = 5e¹; e² = e¹; v² = v¹; u² = u¹; μ = 0.5u² + 0.25.
//! At x = 1: e¹ = 2.5, u¹ = 12.5, μ = 6.5, action = tanh(6.5).
//! LRP (ε → 0): the head's bias absorbs 0.25, so 6.25 reaches u¹; global1 splits it
//! 2.5 : 10 between Σe¹ and Σv¹ (1.25 and 5); Σv¹ splits 7.5 : 2.5 (3.75, 1.25), both flow
//! back to e¹, which so holds 1.25 + 3.75 + 1.25 = 6.25; edge1 gives x its share 2/2.5 of it,
//! R_x = 5, and its bias absorbs 1.25. Check: 5 + 0.25 + 1.25 = 6.5 = μ, and
//! x · dμ/dx = 0.5 · (2 + 6 + 2) = 5.
mod common;
use common::{Net, blob, leak};
use gnrel_reference::{ActionRow, Topology};
use gnrel_runtime::{Aggregation, Policy, Relevance, RelevanceWorkspace, Rule, Workspace};

type P = Policy<'static, 2, 1, 1, 1, 1>;

fn tiny() -> Net {
    let topology = Topology {
        robot: "Tiny-v0".into(),
        nodes: 2,
        edge_in: 1,
        node_in: 0,
        senders: vec![0],
        receivers: vec![1],
        obs_slot: vec![0],
        obs_component: vec![0],
        components: vec!["body".into()],
        actions: vec![ActionRow { actuator: "motor".into(), joint: "hinge".into(), component: 0, ctrl: [-1.0, 1.0] }],
        thresholds: [0.25, 0.5, 0.75],
        epsilon: 1e-6,
        fault_table: Vec::new(),
        detector: Vec::new(),
        robot_file: Vec::new(),
        model: Vec::new(),
    };
    Net {
        topology,
        width: 1,
        aggregation: Aggregation::Sum,
        layers: [
            vec![2.0, 0.5],                // edge1: w, b(edge 0)
            vec![1.0, 3.0, 0.0, 0.0],      // node1: w_in, w_out, b(node 0), b(node 1)
            vec![1.0, 1.0, 0.0],           // global1: w_e, w_v, b
            vec![1.0, 0.0],                // edge2
            vec![0.0, 0.0, 1.0, 0.0, 0.0], // node2: w_in, w_out, w_v, b0, b1
            vec![0.0, 0.0, 1.0, 0.0],      // global2: w_e, w_v, w_u, b
            vec![0.0, 0.0, 0.5, 0.25],     // mean
            vec![0.0, 0.0, 0.0, -1.0],     // log_std
        ],
        weights: gnrel_runtime::WeightType::F32,
    }
}

#[test]
fn act_matches_hand_computation() {
    let p = P::parse(leak(blob(&tiny()))).expect("parse");
    let mut ws = Workspace::new();
    let a = p.act(&[1.0], &mut ws).expect("act");
    assert!((a[0] - 6.5f32.tanh()).abs() < 1e-6);
    assert_eq!(ws.mu()[0], 6.5);
    let mut ls = [0.0];
    p.log_std(&ws, &mut ls).expect("log_std");
    assert_eq!(ls[0], -1.0);
    // Below the kink of e¹ (2x + 0.5 < 0) everything is the biases: μ = 0.25.
    p.act(&[-1.0], &mut ws).expect("act");
    assert_eq!(ws.mu()[0], 0.25);
}

#[test]
fn relevance_matches_hand_computation() {
    let p = P::parse(leak(blob(&tiny()))).expect("parse");
    let (mut ws, mut rw, mut rel) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new());
    p.act(&[1.0], &mut ws).expect("act");
    for rule in [Rule::Epsilon(1e-9), Rule::Z_PLUS] {
        p.relevance(&ws, &mut rw, rule, &mut rel).expect("relevance");
        assert!((rel.get(0, 0) - 5.0).abs() < 1e-5, "{rule:?}: {}", rel.get(0, 0));
        assert!((rel.absorbed_bias(0) - 1.5).abs() < 1e-5, "{rule:?}: {}", rel.absorbed_bias(0));
        assert!(rel.absorbed_stabilizer(0).abs() < 1e-5);
        assert_eq!(rel.mu(0), 6.5);
    }
    // A large ε absorbs visibly: the head alone keeps 6.5·(1 − 6.5/7.5) of the relevance.
    p.relevance(&ws, &mut rw, Rule::Epsilon(1.0), &mut rel).expect("relevance");
    assert!(rel.get(0, 0) < 4.0 && rel.absorbed_stabilizer(0) > 0.8);
    let total = rel.get(0, 0) + rel.absorbed_bias(0) + rel.absorbed_stabilizer(0);
    assert!((total - 6.5).abs() < 1e-5, "conservation with large ε: {total}");
}

#[test]
fn relevance_needs_a_forward_pass() {
    let p = P::parse(leak(blob(&tiny()))).expect("parse");
    let (mut ws, mut rw, mut rel) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new());
    assert_eq!(p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel), Err(gnrel_runtime::RunError::NoForwardPass));
    // A refused observation invalidates the previous forward pass too.
    p.act(&[1.0], &mut ws).expect("act");
    assert!(p.act(&[f32::NAN], &mut ws).is_err());
    assert_eq!(p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel), Err(gnrel_runtime::RunError::NoForwardPass));
}
