//! Property tests of LRP against independent references:
//! * conservation — Σ input relevance + absorbed = μ_a, for sum, mean and max aggregation,
//!   with and without biases, for the ε and αβ rules;
//! * oracle — with ε → 0 the ε-rule equals gradient × input, the gradient taken by central
//!   finite differences of an independent f64 model.
mod common;
use common::{Net, blob, forward64, grad_x_input, leak, random_net, random_obs};
use gnrel_runtime::{Aggregation, Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
use proptest::prelude::*;

type P = Policy<'static, 9, 8, 16, 5, 4>;

fn aggregation() -> impl Strategy<Value = Aggregation> {
    prop_oneof![Just(Aggregation::Sum), Just(Aggregation::Mean), Just(Aggregation::Max)]
}

prop_compose! {
    fn net()(seed in any::<u64>(), nodes in 2usize..=9, edge_in in 1usize..=5, node_in in 0usize..=3,
             width in 1usize..=16, actions in 1usize..=4, agg in aggregation(), biased in any::<bool>()) -> Net {
        random_net(seed, nodes, edge_in, node_in, width, actions, agg, if biased { 0.3 } else { 0.0 })
    }
}

fn total(p: &P, rel: &Relevance<9, 8, 5, 4>, a: usize) -> (f64, f64) {
    let inputs: Vec<f64> = (0..p.dims().obs).map(|i| f64::from(p.obs_relevance(rel, a, i))).collect();
    let (bias, stabilizer) = (f64::from(rel.absorbed_bias(a)), f64::from(rel.absorbed_stabilizer(a)));
    // The bias and the stabiliser may absorb large amounts of opposite sign: both count in the
    // magnitude the f32 sums carried (CI found Σ within 1.2e-5 of μ where they cancelled).
    let magnitude = inputs.iter().map(|r| r.abs()).sum::<f64>() + bias.abs() + stabilizer.abs();
    (inputs.iter().sum::<f64>() + bias + stabilizer, magnitude)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn relevance_is_conserved(net in net(), obs_seed in any::<u64>(), rule_pick in 0u8..3) {
        let p = P::parse(leak(blob(&net))).expect("parse");
        let (mut ws, mut rw, mut rel) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new());
        p.act(&random_obs(&net, obs_seed), &mut ws).expect("act");
        let rule = match rule_pick { 0 => Rule::Epsilon(1e-6), 1 => Rule::Z_PLUS, _ => Rule::AlphaBeta { alpha: 2.0, beta: 1.0 } };
        p.relevance(&ws, &mut rw, rule, &mut rel).expect("relevance");
        for a in 0..net.dims().actions {
            let mu = f64::from(ws.mu()[a]);
            let (sum, magnitude) = total(&p, &rel, a);
            // f32 relevance: the error scales with the magnitude of the summed terms, and the sums
            // run over a few hundred terms per path (9 nodes, width 16), whose f32 bound n·u is
            // 1.8e-5; measured worst over 20,000 cases 1.3e-5 (CI found one above the 1e-5 that
            // stood here before).
            let tol = 5e-5 * mu.abs().max(magnitude).max(1e-3);
            prop_assert!((sum - mu).abs() <= tol, "{rule:?} action {a}: Σ = {sum}, μ = {mu}, |terms| = {magnitude}");
            // Components partition the inputs.
            let by_component: f64 = (0..net.dims().components).map(|c| f64::from(rel.get(a, c))).sum();
            let absorbed = f64::from(rel.absorbed_bias(a)) + f64::from(rel.absorbed_stabilizer(a));
            prop_assert!((by_component + absorbed - mu).abs() <= tol);
        }
        // Each component's share of the magnitude: Σ_a |R[a][c]| over the whole matrix's,
        // summing to 1 (or all 0 when the matrix is), entries past the components untouched.
        let nc = net.dims().components;
        let mut shares = [7.0_f32; 10];
        prop_assert_eq!(rel.shares_into(&mut shares), nc);
        let magnitude = |c: usize| (0..net.dims().actions).map(|a| f64::from(rel.get(a, c).abs())).sum::<f64>();
        let whole: f64 = (0..nc).map(magnitude).sum();
        for c in 0..nc {
            let want = if whole > 0.0 { magnitude(c) / whole } else { 0.0 };
            prop_assert!((f64::from(shares[c]) - want).abs() <= 1e-5, "component {c}: {} against {want}", shares[c]);
        }
        prop_assert!(shares[nc..].iter().all(|&s| s == 7.0));
        prop_assert_eq!(rel.shares_into(&mut shares[..1]), 1.min(nc));
    }

    /// The relevance does not depend on how many actions go down the graph together: a scratch
    /// of 1 or 3 lanes (4 and 2 passes of a 4-action net) gives the 4-lane result bit for bit.
    #[test]
    fn relevance_does_not_depend_on_the_lanes(net in net(), obs_seed in any::<u64>(), rule_pick in 0u8..3) {
        let p = P::parse(leak(blob(&net))).expect("parse");
        let mut ws = Workspace::new();
        p.act(&random_obs(&net, obs_seed), &mut ws).expect("act");
        let rule = match rule_pick { 0 => Rule::Epsilon(1e-2), 1 => Rule::Z_PLUS, _ => Rule::AlphaBeta { alpha: 2.0, beta: 1.0 } };
        let mut wide = Relevance::new();
        p.relevance(&ws, &mut RelevanceWorkspace::new(), rule, &mut wide).expect("relevance");
        let (mut one, mut three) = (Relevance::new(), Relevance::new());
        p.relevance_in(&ws, &mut RelevanceWorkspace::<9, 8, 16, 5, 1>::new(), rule, &mut one).expect("1 lane");
        p.relevance_in(&ws, &mut RelevanceWorkspace::<9, 8, 16, 5, 3>::new(), rule, &mut three).expect("3 lanes");
        let d = net.dims();
        for r in [&one, &three] {
            for a in 0..d.actions {
                prop_assert_eq!(r.absorbed_bias(a).to_bits(), wide.absorbed_bias(a).to_bits());
                prop_assert_eq!(r.absorbed_stabilizer(a).to_bits(), wide.absorbed_stabilizer(a).to_bits());
                for c in 0..d.components {
                    prop_assert_eq!(r.get(a, c).to_bits(), wide.get(a, c).to_bits(), "action {} component {}", a, c);
                }
                for i in 0..d.obs {
                    prop_assert_eq!(p.obs_relevance(r, a, i).to_bits(), p.obs_relevance(&wide, a, i).to_bits());
                }
            }
        }
    }

    #[test]
    fn epsilon_to_zero_is_gradient_times_input(net in net(), obs_seed in any::<u64>()) {
        let obs32 = random_obs(&net, obs_seed);
        let obs: Vec<f64> = obs32.iter().map(|&x| f64::from(x)).collect();
        let reference = grad_x_input(&net, &obs, 1e-6);
        prop_assume!(reference.is_some(), "a finite-difference step crossed a ReLU kink or max switch");
        // Near a kink in unit space the ε-rule (ε = 1e-9) absorbs ε / z of a unit's relevance
        // and f32 resolves z only to ~1e-7 of its terms: a unit at z = 4e-7 moved one relevance
        // by 0.26 % (found by CI). The identity is the ε → 0 limit, so it is checked where every
        // active unit's z ≥ 1e-5 (ε / z ≤ 1e-4).
        let model = gnrel_reference::GnPolicy::new(&net);
        prop_assume!(model.smallest_active_preactivation(&model.forward(&obs)) >= 1e-5, "an active unit within 1e-5 of its kink");
        let reference = reference.expect("checked");
        let p = P::parse(leak(blob(&net))).expect("parse");
        let (mut ws, mut rw, mut rel) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new());
        p.act(&obs32, &mut ws).expect("act");
        let (mu64, _) = forward64(&net, &obs);
        for a in 0..net.dims().actions {
            prop_assert!((f64::from(ws.mu()[a]) - mu64[a]).abs() <= 1e-4 * mu64[a].abs().max(1.0), "μ vs f64 reference");
        }
        p.relevance(&ws, &mut rw, Rule::Epsilon(1e-9), &mut rel).expect("relevance");
        for a in 0..net.dims().actions {
            // The head is a unit too: its ε-denominator scales the whole row by μ / (μ + ε), so a
            // row is compared where |μ| ≥ 1e-5 (the case CI found had a near-zero μ).
            if mu64[a].abs() < 1e-5 {
                continue;
            }
            let scale = reference[a].iter().fold(1e-3f64, |m, r| m.max(r.abs()));
            for (i, want) in reference[a].iter().enumerate() {
                let got = f64::from(p.obs_relevance(&rel, a, i));
                prop_assert!((got - want).abs() <= 2e-3 * scale, "action {a} obs {i}: LRP {got} vs grad×input {want} (scale {scale})");
            }
        }
    }
}
