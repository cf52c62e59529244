//! Checkpoint → blob → runtime equals checkpoint → host model and the trainer's own network, on
//! the same inputs (trained weights, both environments, all three aggregations).
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_runtime::Workspace;
use gnrel_trainer::run::{Quiet, Start, load_checkpoint, policy_weights};
use gnrel_trainer::{Aggregation, Arch, TrainConfig, train};

type P<'a> = gnrel_runtime::Policy<'a, 8, 7, 32, 6, 6>;

#[test]
fn blob_on_the_runtime_equals_checkpoint_on_the_host_model_and_trainer() {
    for (robot, agg) in [(Robot::HalfCheetah, Aggregation::Sum), (Robot::Walker2d, Aggregation::Mean), (Robot::Walker2d, Aggregation::Max)]
    {
        let mut cfg = TrainConfig::new(robot.id(), Arch::Gn, 600, 11);
        cfg.width = 16;
        cfg.aggregation = agg;
        cfg.critic_hidden = vec![32, 32];
        cfg.sac.batch = 32;
        cfg.learning_starts = 200;
        cfg.eval_every = 0;
        cfg.final_eval_episodes = 1;
        cfg.buffer_size = 1000;
        let dir = std::env::temp_dir().join(format!("gnrel-export-{}-{}-{agg:?}", std::process::id(), robot.id()));
        let _ = std::fs::remove_dir_all(&dir);
        train(&cfg, &dir, Start::Fresh, &mut Quiet).expect("train");
        let mut state = load_checkpoint(&dir.join("checkpoint.bin")).expect("checkpoint");
        let mut env = Env::new(robot, 2).expect("env");
        let weights = policy_weights(&state.config, &state.sac, env.graph(), &state.sac.actor_p).expect("GN actor");
        let blob = weights.to_blob().expect("blob");
        let host = gnrel_tests::host_model(&weights);
        let policy = P::parse(&blob).expect("parse");
        let mut ws = Box::new(Workspace::new());
        let mut obs = env.reset();
        let (mut worst_rt, mut worst_tr, mut worst_mu, mut worst_ls) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for _ in 0..200 {
            let o32: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
            let o64: Vec<f64> = o32.iter().map(|&x| f64::from(x)).collect();
            let h = host.forward(&o64);
            let rt: Vec<f64> = policy.act(&o32, &mut ws).expect("act").iter().map(|&x| f64::from(x)).collect();
            let tr = state.sac.act_deterministic(&o32);
            let (mu, raw_ls) = state.sac.actor_heads(&o32);
            let mut ls = [0.0f32; 6];
            policy.log_std(&ws, &mut ls).expect("log_std");
            for j in 0..rt.len() {
                worst_rt = worst_rt.max((rt[j] - h.action[j]).abs());
                worst_tr = worst_tr.max((f64::from(tr[j]) - h.action[j]).abs());
                worst_ls = worst_ls.max((f64::from(ls[j]) - h.log_std[j]).abs());
                worst_mu = worst_mu.max((f64::from(mu[j]) - h.mu[j]).abs());
                worst_ls = worst_ls.max((f64::from(raw_ls[j]) - h.log_std[j]).abs());
            }
            let s = env.step(&rt).expect("step");
            obs = s.obs;
            if s.terminated || s.truncated {
                obs = env.reset();
            }
        }
        eprintln!(
            "{} {agg:?}: max |a_runtime − a_host| {worst_rt:.2e}, |a_trainer − a_host| {worst_tr:.2e}, |μ_trainer − μ_host| {worst_mu:.2e}, log-std head {worst_ls:.2e}",
            robot.id()
        );
        assert!(worst_rt <= 1e-5 && worst_tr <= 1e-5, "actions: runtime {worst_rt}, trainer {worst_tr}");
        assert!(worst_mu <= 1e-4 && worst_ls <= 1e-4, "heads: μ {worst_mu}, log-std {worst_ls}");
    }
}
