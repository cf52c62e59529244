//! Shared set-up of the benchmarks: randomly initialised GN policies on real robot graphs.
use gnrel_firmware_check::{Case, ShippedPolicy};
use gnrel_models::RobotGraph;
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_reference::PolicyWeights;
use gnrel_runtime::{Aggregation, Dims};

/// A randomly initialised policy blob for `robot` at `width`, and a batch of observations
/// from the robot's own closed loop under a constant action (so ReLU activity is realistic);
/// for a robot with a graph but no environment (Ant), uniform observations in [−1, 1].
pub fn setup(robot: &Robot, width: usize, seed: u64) -> (&'static [u8], Vec<Vec<f32>>, Dims) {
    let graph = RobotGraph::for_robot(robot).expect("robot graph (run scripts/setup.sh)");
    let weights = PolicyWeights::random(graph.topology(), width, Aggregation::Sum, seed);
    let dims = weights.dims();
    let blob: &'static [u8] = Box::leak(weights.to_blob().expect("blob").into_boxed_slice());
    let Ok(mut env) = gnrel_models::env::Env::new(robot, seed) else {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let obs = (0..64).map(|_| (0..graph.obs.len()).map(|_| rng.random_range(-1.0f32..1.0)).collect()).collect();
        return (blob, obs, dims);
    };
    let mut obs = Vec::new();
    let mut o = env.reset();
    let zero = vec![0.1; env.action_dim()];
    for _ in 0..64 {
        obs.push(o.iter().map(|&x| x as f32).collect());
        let s = env.step(&zero).expect("step");
        o = if s.terminated { env.reset() } else { s.obs };
    }
    (blob, obs, dims)
}

/// Dense multiply-accumulates of the relevance matrix for all actions, counted from the
/// shapes the way the ε-rule pass runs them: every layer's transposed product once per action
/// (the mean head's is a column read, counted as such), plus the raw-input layer.
pub fn relevance_macs(d: &Dims) -> usize {
    let s = d.layer_shapes();
    let items = [d.edges, d.nodes, 1, d.edges, d.nodes, 1];
    let hidden: usize = s[..6].iter().zip(items).map(|([r, c, _], n)| r * c * n).sum();
    d.actions * (hidden + s[6][0])
}

/// A randomly initialised blob on the Humanoid body tree (`humanoid.xml` of gymnasium: 14 nodes,
/// 13 edges, 17 actuated hinges), read with Ant-v5's observation layout (qpos without the root's
/// x, y; qvel; every body's contact force), since gnrel has no Humanoid environment: a graph of
/// Humanoid's size (Humanoid-v5 also observes cinert, cvel and qfrc_actuator, which would only
/// widen the node features), and uniform observations in [−1, 1].
pub fn setup_humanoid(width: usize, seed: u64) -> (&'static [u8], Vec<Vec<f32>>, Dims) {
    use rand::{Rng, SeedableRng};
    let xml = gnrel_models::sim::assets_dir().expect("assets (run scripts/setup.sh)").join("humanoid.xml");
    let model = gnrel_models::sim::load_xml(&xml).expect("humanoid.xml (run scripts/setup.sh)");
    let graph = RobotGraph::from_model(
        &model,
        "Humanoid-v5",
        &BuiltIn::Ant.robot().spec().obs,
        &gnrel_models::robot::ActionLayout::CTRL_RANGE,
        None,
    )
    .expect("humanoid graph");
    let weights = PolicyWeights::random(graph.topology(), width, Aggregation::Sum, seed);
    let dims = weights.dims();
    let blob: &'static [u8] = Box::leak(weights.to_blob().expect("blob").into_boxed_slice());
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let obs = (0..64).map(|_| (0..graph.obs.len()).map(|_| rng.random_range(-1.0f32..1.0)).collect()).collect();
    (blob, obs, dims)
}

/// The shipped policy `name` (`half_cheetah` or `walker2d`) as the firmware check embeds it, and
/// its recorded observations (`firmware/data/`), one vector per step: the inputs the instruction
/// guards and the peer comparison share.
/// The shipped case `name` parsed with the benchmarks' capacities, or the `usage` line and exit
/// status 2 (what every benchmark binary answers a wrong argument with).
pub fn shipped_or_exit(name: Option<&String>, usage: &str) -> (&'static Case, ShippedPolicy<'static>, Vec<Vec<f32>>) {
    let Some((case, obs)) = name.and_then(|n| shipped_case(n)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    (case, ShippedPolicy::parse(case.blob).expect("shipped blob"), obs)
}

/// A shipped case and its recorded observations (`f32` rows).
pub fn shipped_case(name: &str) -> Option<(&'static gnrel_firmware_check::Case, Vec<Vec<f32>>)> {
    let case = gnrel_firmware_check::CASES.iter().find(|c| c.name == name)?;
    Some((case, observations(case)))
}

/// A case's recorded observations, one `f32` vector per step.
pub fn observations(case: &Case) -> Vec<Vec<f32>> {
    case.obs
        .chunks_exact(4 * case.obs_dim)
        .map(|step| step.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        .collect()
}
