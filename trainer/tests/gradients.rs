//! Hand-written backward passes against central finite differences: the dense layer, the MLP,
//! the graph network (sum, mean, max aggregation; parameters and inputs), and end to end the
//! SAC critic and actor losses (through sampling, squashing, log-prob and both critics).
//!
//! Networks are f32, so differences use h = 1e-3 (2e-4 for max aggregation) with f64 accumulation of the scalar being
//! differentiated. The check is on the whole gradient vector: ‖g − g_fd‖ ≤ 1 % ‖g_fd‖ (a
//! missing term, wrong sign or factor fails by orders of magnitude), and every element within
//! 2 % + an absolute floor, up to 1 % of elements (a ReLU kink inside ±h spoils its element).
use gnrel_trainer::Aggregation;
use gnrel_trainer::gn::{Gn, GnSpec};
use gnrel_trainer::nn::{Mlp, MlpCache};
use gnrel_trainer::replay::Batch;
use gnrel_trainer::sac::{Net, Sac, SacConfig};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const H: f32 = 1e-3;

fn check(name: &str, analytic: &[f32], f: impl FnMut(usize, f32) -> f64, n: usize) {
    check_h(name, analytic, f, n, H);
}

fn check_h(name: &str, analytic: &[f32], mut f: impl FnMut(usize, f32) -> f64, n: usize, h: f32) {
    let fd: Vec<f64> = (0..n).map(|i| (f(i, h) - f(i, -h)) / (2.0 * f64::from(h))).collect();
    let norm = fd.iter().map(|x| x * x).sum::<f64>().sqrt();
    let err = analytic.iter().zip(&fd).map(|(a, d)| (f64::from(*a) - d).powi(2)).sum::<f64>().sqrt();
    assert!(norm > 1e-6, "{name}: gradient is zero, nothing checked");
    let floor = 1e-3 * norm / (n as f64).sqrt() + 2e-4;
    let bad: Vec<usize> = (0..n).filter(|&i| (f64::from(analytic[i]) - fd[i]).abs() > 0.02 * fd[i].abs() + floor).collect();
    assert!(
        err <= 0.01 * norm,
        "{name}: ‖g − g_fd‖ = {err:.3e} vs ‖g_fd‖ = {norm:.3e}; first bad {:?}",
        bad.first().map(|&i| (i, analytic[i], fd[i]))
    );
    assert!(
        bad.len() * 100 <= n,
        "{name}: {} of {n} elements off, e.g. {:?}",
        bad.len(),
        bad.iter().take(3).map(|&i| (i, analytic[i], fd[i])).collect::<Vec<_>>()
    );
}

/// `f` of `v` with `v[i]` moved by `h` (restored afterwards).
fn perturbed(v: &mut [f32], i: usize, h: f32, f: impl FnOnce(&[f32]) -> f64) -> f64 {
    let old = v[i];
    v[i] += h;
    let y = f(v);
    v[i] = old;
    y
}

fn randn(rng: &mut Pcg64, n: usize, scale: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-scale..scale)).collect()
}

fn dot(c: &[f32], y: &[f32]) -> f64 {
    c.iter().zip(y).map(|(a, b)| f64::from(*a) * f64::from(*b)).sum()
}

#[test]
fn mlp_parameters_and_inputs() {
    let mut rng = Pcg64::seed_from_u64(1);
    for hidden in [vec![], vec![7], vec![9, 6]] {
        let mlp = Mlp::new(5, &hidden, 3);
        let mut p = Net::Mlp(mlp.clone()).init(&mut rng);
        let b = 4;
        let mut x = randn(&mut rng, b * 5, 1.0);
        let c = randn(&mut rng, b * 3, 1.0);
        let mut cache = MlpCache::default();
        mlp.forward(&p, &x, b, &mut cache);
        let mut g = vec![0.0; p.len()];
        let mut dx = Vec::new();
        mlp.backward(&p, &mut cache, &c, Some(&mut g), Some(&mut dx));
        let eval = |p: &[f32], x: &[f32]| {
            let mut cc = MlpCache::default();
            mlp.forward(p, x, b, &mut cc);
            dot(&c, cc.output())
        };
        let n = p.len();
        check(&format!("mlp {hidden:?} params"), &g, |i, h| perturbed(&mut p, i, h, |p| eval(p, &x)), n);
        let nx = x.len();
        check(&format!("mlp {hidden:?} inputs"), &dx, |i, h| perturbed(&mut x, i, h, |x| eval(&p, x)), nx);
    }
}

/// A 6-node tree with a node of three children, a padded edge slot and node features.
fn tree_spec(aggregation: Aggregation, heads: Vec<usize>) -> GnSpec {
    let senders = vec![0, 1, 1, 1, 2];
    let receivers = vec![1, 2, 3, 4, 5];
    let (ne, ein, nin) = (5, 3, 2);
    // Observation elements: all edge slots but one (padding), and node features of nodes 1..6.
    let mut slot: Vec<usize> = (0..ne * ein).filter(|&s| s != 4).collect();
    slot.extend((1..6).flat_map(|v| (0..nin).map(move |c| ne * ein + v * nin + c)));
    GnSpec { nodes: 6, senders, receivers, edge_in: ein, node_in: nin, width: 6, heads, aggregation, slot }
}

#[test]
fn graph_network_parameters_and_inputs() {
    for aggregation in [Aggregation::Sum, Aggregation::Mean, Aggregation::Max] {
        let mut rng = Pcg64::seed_from_u64(2);
        let gn = Gn::new(tree_spec(aggregation, vec![3, 2]));
        let net = Net::Gn(gn);
        let mut p = net.init(&mut rng);
        let b = 3;
        let mut x = randn(&mut rng, b * net.input(), 1.5);
        let c = randn(&mut rng, b * net.output(), 1.0);
        let mut cache = gnrel_trainer::sac::NetCache::default();
        net.forward(&p, &x, b, &mut cache);
        let mut g = vec![0.0; p.len()];
        let mut dx = Vec::new();
        net.backward(&p, &mut cache, &c, Some(&mut g), Some(&mut dx));
        let eval = |p: &[f32], x: &[f32]| {
            let mut cc = Default::default();
            net.forward(p, x, b, &mut cc);
            dot(&c, &cc.out)
        };
        let n = p.len();
        // Max switches its winner when two members come within ±h: a smaller step keeps the
        // difference on one side of the switch.
        let step = if aggregation == Aggregation::Max { 2e-4 } else { H };
        check_h(&format!("gn {aggregation:?} params"), &g, |i, h| perturbed(&mut p, i, h, |p| eval(p, &x)), n, step);
        let nx = x.len();
        check_h(&format!("gn {aggregation:?} inputs"), &dx, |i, h| perturbed(&mut x, i, h, |x| eval(&p, x)), nx, step);
    }
}

/// The backward pass with its parameter gradients on a second thread gives the same bits as
/// on one, for every aggregation, with and without the input gradient.
#[test]
fn graph_network_split_backward_is_bit_identical() {
    for aggregation in [Aggregation::Sum, Aggregation::Mean, Aggregation::Max] {
        let mut rng = Pcg64::seed_from_u64(12);
        let net = Net::Gn(Gn::new(tree_spec(aggregation, vec![3, 2])));
        let p = net.init(&mut rng);
        let b = 7;
        let x = randn(&mut rng, b * net.input(), 1.5);
        let c = randn(&mut rng, b * net.output(), 1.0);
        let run = |split: bool, with_dx: bool| {
            let mut cache = gnrel_trainer::sac::NetCache::default();
            net.forward(&p, &x, b, &mut cache);
            let mut g = vec![0.25; p.len()];
            let mut dx = Vec::new();
            net.backward_split(&p, &mut cache, &c, Some(&mut g), with_dx.then_some(&mut dx), split);
            (g.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), dx.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
        };
        for with_dx in [false, true] {
            let (one, two) = (run(false, with_dx), run(true, with_dx));
            assert!(one.0.iter().any(|&v| v != 0.25f32.to_bits()), "{aggregation:?}: no gradient");
            assert_eq!(one.1.is_empty(), !with_dx);
            assert_eq!(one, two, "{aggregation:?}, input gradient {with_dx}");
        }
    }
}

/// Every layer's block of the GN gradient is checked on its own, so that a small layer's
/// error cannot hide inside the norm of a big one.
#[test]
fn graph_network_layer_by_layer() {
    let mut rng = Pcg64::seed_from_u64(3);
    let gn = Gn::new(tree_spec(Aggregation::Sum, vec![2, 2]));
    let layers = gn.layers.clone();
    let net = Net::Gn(gn);
    let mut p = net.init(&mut rng);
    let b = 2;
    let x = randn(&mut rng, b * net.input(), 1.5);
    let c = randn(&mut rng, b * net.output(), 1.0);
    let mut cache = Default::default();
    net.forward(&p, &x, b, &mut cache);
    let mut g = vec![0.0; p.len()];
    net.backward(&p, &mut cache, &c, Some(&mut g), None);
    for (l, d) in layers.iter().enumerate() {
        let range = d.offset..d.offset + d.len();
        check(
            &format!("gn layer {l}"),
            &g[range.clone()],
            |i, h| {
                let i = range.start + i;
                let old = p[i];
                p[i] += h;
                let mut cc = Default::default();
                net.forward(&p, &x, b, &mut cc);
                p[i] = old;
                dot(&c, &cc.out)
            },
            d.len(),
        );
    }
}

fn batch(rng: &mut Pcg64, b: usize, od: usize, ad: usize) -> Batch {
    Batch {
        len: b,
        obs_dim: od,
        act_dim: ad,
        obs: randn(rng, b * od, 1.0),
        act: randn(rng, b * ad, 0.9),
        rew: randn(rng, b, 1.0),
        next_obs: randn(rng, b * od, 1.0),
        term: (0..b).map(|r| f32::from(u8::from(r % 3 == 0))).collect(),
    }
}

fn learners() -> Vec<(&'static str, Sac)> {
    let spec = tree_spec(Aggregation::Sum, vec![2, 2]);
    let od = spec.slot.len();
    let mut critic_spec = spec.clone();
    // Critic: the two actions become a fourth feature of edges 1 and 3.
    critic_spec.edge_in = 4;
    critic_spec.heads = vec![1];
    critic_spec.slot = spec.slot.iter().map(|&s| if s < 15 { (s / 3) * 4 + s % 3 } else { s - 15 + 20 }).collect();
    critic_spec.slot.extend([4 + 3, 3 * 4 + 3]);
    let ctrl = [[-1.0, 1.0], [-0.4, 0.8]];
    let cfg = SacConfig { alpha: 0.3, ..SacConfig::default() };
    let mut rng = Pcg64::seed_from_u64(4);
    vec![
        (
            "gn actor, mlp critic",
            Sac::new(cfg.clone(), Net::Gn(Gn::new(spec.clone())), Net::Mlp(Mlp::new(od + 2, &[8, 8], 1)), &ctrl, &mut rng),
        ),
        ("mlp actor, gn critic", Sac::new(cfg, Net::Mlp(Mlp::new(od, &[8], 4)), Net::Gn(Gn::new(critic_spec)), &ctrl, &mut rng)),
    ]
}

#[test]
fn sac_critic_loss_end_to_end() {
    for (name, mut sac) in learners() {
        let mut rng = Pcg64::seed_from_u64(5);
        let bt = batch(&mut rng, 5, sac.actor.input(), 2);
        let (_, g) = sac.critic_loss_and_grad(0, &bt, &mut Pcg64::seed_from_u64(6));
        let n = g.len();
        check(
            &format!("{name}: critic loss"),
            &g,
            |i, h| {
                let old = sac.q_p[0][i];
                sac.q_p[0][i] += h;
                let (l, _) = sac.critic_loss_and_grad(0, &bt, &mut Pcg64::seed_from_u64(6));
                sac.q_p[0][i] = old;
                l
            },
            n,
        );
    }
}

#[test]
fn sac_actor_loss_end_to_end() {
    for (name, mut sac) in learners() {
        let mut rng = Pcg64::seed_from_u64(7);
        let b = 5;
        let obs = randn(&mut rng, b * sac.actor.input(), 1.0);
        let (_, g) = sac.actor_loss_and_grad(&obs, b, &mut Pcg64::seed_from_u64(8));
        let n = g.len();
        check(
            &format!("{name}: actor loss"),
            &g,
            |i, h| {
                let old = sac.actor_p[i];
                sac.actor_p[i] += h;
                let (l, _) = sac.actor_loss_and_grad(&obs, b, &mut Pcg64::seed_from_u64(8));
                sac.actor_p[i] = old;
                l
            },
            n,
        );
    }
}

#[test]
fn two_threads_give_bit_identical_updates() {
    for (name, sac) in learners() {
        let runs: Vec<Sac> = [1, 2]
            .into_iter()
            .map(|threads| {
                let mut s = sac.clone();
                s.set_threads(threads);
                assert_eq!(s.threads(), threads);
                let mut rng = Pcg64::seed_from_u64(9);
                for _ in 0..4 {
                    let bt = batch(&mut rng, 6, s.actor.input(), 2);
                    s.update(&bt, &mut rng);
                }
                s
            })
            .collect();
        let (one, two) = (&runs[0], &runs[1]);
        assert_ne!(one.actor_p, sac.actor_p, "{name}: the updates changed nothing");
        assert_eq!(one.actor_p, two.actor_p, "{name}: actor");
        assert_eq!(one.q_p, two.q_p, "{name}: critics");
        assert_eq!(one.q_target, two.q_target, "{name}: targets");
        assert_eq!(one.log_alpha.to_bits(), two.log_alpha.to_bits(), "{name}: temperature");
    }
}

/// The same at the shipped recipe's size (GN width 32 on HalfCheetah, MLP critics 256×256,
/// batch 256).
#[test]
fn two_threads_give_bit_identical_updates_at_full_size() {
    let env = gnrel_models::env::Env::new(&gnrel_models::robot::BuiltIn::HalfCheetah.robot(), 0).expect("env");
    let cfg = gnrel_trainer::TrainConfig { width: 32, ..gnrel_trainer::TrainConfig::new("half-cheetah", gnrel_trainer::Arch::Gn, 1, 0) };
    let base = gnrel_trainer::learner::learner(&cfg, &env, &mut Pcg64::seed_from_u64(1));
    let runs: Vec<Sac> = [1, 2]
        .into_iter()
        .map(|threads| {
            let mut s = base.clone();
            s.set_threads(threads);
            let mut rng = Pcg64::seed_from_u64(2);
            for _ in 0..2 {
                let bt = batch(&mut rng, 256, env.obs_dim(), env.action_dim());
                s.update(&bt, &mut rng);
            }
            s
        })
        .collect();
    assert_ne!(runs[0].actor_p, base.actor_p);
    assert_eq!(runs[0].actor_p, runs[1].actor_p, "actor");
    assert_eq!(runs[0].q_p, runs[1].q_p, "critics");
}
