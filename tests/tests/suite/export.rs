//! Checkpoint → blob → runtime equals checkpoint → host model and the trainer's own network, on
//! the same inputs (trained weights, both environments, all three aggregations).
use gnrel_models::controllers::RuntimeController;
use gnrel_models::env::Env;
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::BuiltIn;
use gnrel_models::rollout::run_episode;
use gnrel_trainer::checkpoint::load_checkpoint;
use gnrel_trainer::export::policy_weights;
use gnrel_trainer::run::{Quiet, Start};
use gnrel_trainer::{Aggregation, TrainConfig, train};

/// Any failure of an episode (the runtime's, MuJoCo's).
type Failure = Box<dyn std::error::Error + Send + Sync>;
type P<'a> = gnrel_runtime::Policy<'a, 8, 7, 32, 6, 6>;

#[test]
fn blob_on_the_runtime_equals_checkpoint_on_the_host_model_and_trainer() {
    for (robot, agg) in [
        (BuiltIn::HalfCheetah.robot(), Aggregation::Sum),
        (BuiltIn::Walker2d.robot(), Aggregation::Mean),
        (BuiltIn::Walker2d.robot(), Aggregation::Max),
    ] {
        let cfg = TrainConfig { width: 16, aggregation: agg, eval_every: 0, buffer_size: 1000, ..TrainConfig::smoke(robot.id(), 600, 11) };
        let dir = std::env::temp_dir().join(format!("gnrel-export-{}-{}-{agg:?}", std::process::id(), robot.id()));
        let _ = std::fs::remove_dir_all(&dir);
        train(&cfg, &robot, &dir, Start::Fresh, &mut Quiet).expect("train");
        let mut state = load_checkpoint(&dir.join("checkpoint.bin"), None).expect("checkpoint").0;
        let env = Env::new(&robot, 2).expect("env");
        let weights = policy_weights(&state.sac, env.graph(), cfg.width, cfg.aggregation, &state.sac.actor_p).expect("GN actor");
        let blob = weights.to_blob().expect("blob");
        let host = gnrel_tests::host_model(&weights);
        let mut runtime = RuntimeController::new(P::parse(&blob).expect("parse"));
        let mut env = FaultyEnv::nominal(env);
        let (mut worst_rt, mut worst_tr, mut worst_mu, mut worst_ls) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut steps = 0;
        while steps < 200 {
            let ep = run_episode(&mut env, &mut runtime, 200 - steps, |rt, tr| -> Result<(), Failure> {
                let o32 = rt.obs_f32();
                let o64: Vec<f64> = o32.iter().map(|&x| f64::from(x)).collect();
                let h = host.forward(&o64);
                let a_tr = state.sac.act_deterministic(o32);
                let (mu, raw_ls) = state.sac.actor_heads(o32);
                let mut ls = [0.0f32; 6];
                rt.policy().log_std(rt.workspace(), &mut ls)?;
                for j in 0..tr.action.len() {
                    worst_rt = worst_rt.max((tr.action[j] - h.action[j]).abs());
                    worst_tr = worst_tr.max((f64::from(a_tr[j]) - h.action[j]).abs());
                    worst_ls = worst_ls.max((f64::from(ls[j]) - h.log_std[j]).abs());
                    worst_mu = worst_mu.max((f64::from(mu[j]) - h.mu[j]).abs());
                    worst_ls = worst_ls.max((f64::from(raw_ls[j]) - h.log_std[j]).abs());
                }
                Ok(())
            })
            .expect("episode");
            steps += ep.steps;
        }
        eprintln!(
            "{} {agg:?}: max |a_runtime − a_host| {worst_rt:.2e}, |a_trainer − a_host| {worst_tr:.2e}, |μ_trainer − μ_host| {worst_mu:.2e}, log-std head {worst_ls:.2e}",
            robot.id()
        );
        assert!(worst_rt <= 1e-5 && worst_tr <= 1e-5, "actions: runtime {worst_rt}, trainer {worst_tr}");
        assert!(worst_mu <= 1e-4 && worst_ls <= 1e-4, "heads: μ {worst_mu}, log-std {worst_ls}");
    }
}
