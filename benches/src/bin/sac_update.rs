//! Milliseconds per SAC update (batch 256: soft target, twin-critic step, actor step through
//! both critics, temperature, Polyak) for actor/critic architectures side by side on one
//! robot's dimensions. Rounds interleave the configurations (A B C … A B C …) so that drift of
//! a shared machine hits them alike; the median per configuration is printed, with its ratio to
//! the first.
//!
//! `cargo run --release -p gnrel-benches --bin sac_update -- [ROBOT] [ROUNDS] [UPDATES] [ONLY]`
//! (`ONLY`: comma-separated configuration indices, e.g. `0,1,5`).
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_trainer::learner::learner;
use gnrel_trainer::nn::{Backend, set_backend};
use gnrel_trainer::replay::{Batch, Replay};
use gnrel_trainer::{Arch, TrainConfig};
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = Robot::from_name(args.get(1).map_or("half-cheetah", String::as_str)).expect("robot");
    let rounds: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let updates: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let env = Env::new(&robot, 0).expect("env");
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let configs: Vec<(String, TrainConfig, Backend)> = [
        ("GN w32 actor, MLP 256x256 critics (default): gemm, 1 thread", Arch::Gn, Arch::Mlp, 32, 256, 1, Backend::Gemm),
        ("  same, gemm, 2 threads", Arch::Gn, Arch::Mlp, 32, 256, 2, Backend::Gemm),
        ("  same, matrixmultiply, 1 thread", Arch::Gn, Arch::Mlp, 32, 256, 1, Backend::MatrixMultiply),
        ("  same, matrixmultiply, 2 threads", Arch::Gn, Arch::Mlp, 32, 256, 2, Backend::MatrixMultiply),
        ("GN w64 actor, MLP 256x256 critics", Arch::Gn, Arch::Mlp, 64, 256, 1, Backend::Gemm),
        ("GN w32 actor, GN w32 critics", Arch::Gn, Arch::Gn, 32, 256, 1, Backend::Gemm),
        ("MLP 256x256 actor and critics: gemm, 1 thread", Arch::Mlp, Arch::Mlp, 32, 256, 1, Backend::Gemm),
        ("  same, gemm, 2 threads", Arch::Mlp, Arch::Mlp, 32, 256, 2, Backend::Gemm),
        ("  same, matrixmultiply, 1 thread", Arch::Mlp, Arch::Mlp, 32, 256, 1, Backend::MatrixMultiply),
    ]
    .into_iter()
    .map(|(name, arch, critic, width, hidden, threads, backend)| {
        let mut c = TrainConfig::new(robot.id(), arch, 1, 0);
        c.critic = critic;
        c.width = width;
        c.actor_hidden = vec![hidden, hidden];
        c.critic_hidden = vec![hidden, hidden];
        c.threads = threads;
        (name.to_owned(), c, backend)
    })
    .enumerate()
    .filter(|(i, _)| args.get(4).is_none_or(|only| only.split(',').any(|o| o.parse() == Ok(*i))))
    .map(|(_, c)| c)
    .collect();
    let backends: Vec<Backend> = configs.iter().map(|c| c.2).collect();
    let configs: Vec<(String, TrainConfig)> = configs.into_iter().map(|(n, c, _)| (n, c)).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let mut replay = Replay::new(10_000, od, ad);
    for _ in 0..10_000 {
        let o: Vec<f32> = (0..od).map(|_| rng.random_range(-1.0..1.0)).collect();
        let n: Vec<f32> = (0..od).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..ad).map(|_| rng.random_range(-1.0..1.0)).collect();
        replay.push(&o, &a, rng.random_range(-1.0..1.0), &n, rng.random_bool(0.05));
    }
    let mut learners: Vec<_> = configs
        .iter()
        .map(|(_, c)| {
            let mut l = learner(c, &env, &mut rng);
            l.set_threads(c.threads);
            l
        })
        .collect();
    let mut batch = Batch::default();
    for (l, b) in learners.iter_mut().zip(&backends) {
        set_backend(*b);
        for _ in 0..3 {
            replay.sample(256, &mut rng, &mut batch);
            l.update(&batch, &mut rng);
        }
    }
    let mut times = vec![Vec::new(); learners.len()];
    for _ in 0..rounds {
        for (i, l) in learners.iter_mut().enumerate() {
            set_backend(backends[i]);
            let t = Instant::now();
            for _ in 0..updates {
                replay.sample(256, &mut rng, &mut batch);
                std::hint::black_box(l.update(&batch, &mut rng));
            }
            times[i].push(t.elapsed().as_secs_f64() * 1e3 / updates as f64);
        }
    }
    println!("{}: one SAC update at batch 256, median of {rounds} interleaved rounds of {updates} updates", robot.id());
    println!("{:<46} {:>10} {:>10} {:>9} {:>12} {:>12}", "actor / critics", "ms/update", "min", "ratio", "actor params", "critic params");
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let base = med(&mut times[0].clone());
    for (i, (name, _)) in configs.iter().enumerate() {
        let m = med(&mut times[i]);
        println!(
            "{name:<46} {m:>10.2} {:>10.2} {:>8.2}x {:>12} {:>12}",
            times[i][0],
            m / base,
            learners[i].actor_p.len(),
            learners[i].q_p[0].len()
        );
    }
}
