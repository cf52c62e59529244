//! The learner of a run: the actor and critic networks for a robot graph, and the GN input
//! layout they share with the blob ([`gn_spec`]).
use crate::config::{Arch, TrainConfig, mix, stream};
use crate::gn::{Gn, GnSpec};
use crate::nn::Mlp;
use crate::sac::{Net, Sac};
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_runtime::Aggregation;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// The GN spec of `graph` for an actor (inputs: the observation) or, with `with_actions`, a
/// critic (inputs: observation ⊕ action; each action element is one more feature of the edge
/// whose child body holds the actuated joint).
pub fn gn_spec(graph: &RobotGraph, width: usize, aggregation: Aggregation, heads: Vec<usize>, with_actions: bool) -> GnSpec {
    let t = graph.topology();
    let ne = t.edges();
    let per_edge: Vec<usize> =
        (0..ne).map(|k| graph.actions.iter().filter(|a| t.edge_of_component(a.component) == Some(k)).count()).collect();
    let extra = if with_actions { per_edge.iter().copied().max().unwrap_or(0) } else { 0 };
    let ein = t.edge_in + extra;
    let remap = |s: usize| if s < ne * t.edge_in { (s / t.edge_in) * ein + s % t.edge_in } else { s - ne * t.edge_in + ne * ein };
    let mut slot: Vec<usize> = t.obs_slot.iter().map(|&s| remap(usize::from(s))).collect();
    if with_actions {
        let mut used = vec![0; ne];
        for a in &graph.actions {
            // Every actuated joint sits on an edge (its body's link to the parent).
            let k = t.edge_of_component(a.component).unwrap_or(0);
            slot.push(k * ein + t.edge_in + used[k]);
            used[k] += 1;
        }
    }
    GnSpec {
        nodes: t.nodes,
        senders: t.senders.iter().map(|&s| usize::from(s)).collect(),
        receivers: t.receivers.iter().map(|&s| usize::from(s)).collect(),
        edge_in: ein,
        node_in: t.node_in,
        width,
        heads,
        aggregation,
        slot,
    }
}

/// Builds the learner of `cfg` for `env`.
pub fn learner(cfg: &TrainConfig, env: &Env, rng: &mut impl Rng) -> Sac {
    let g = env.graph();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let actor = match cfg.arch {
        Arch::Gn => Net::Gn(Gn::new(gn_spec(g, cfg.width, cfg.aggregation, vec![ad, ad], false))),
        Arch::Mlp => Net::Mlp(Mlp::new(od, &cfg.actor_hidden, 2 * ad)),
    };
    let critic = match cfg.critic {
        Arch::Gn => Net::Gn(Gn::new(gn_spec(g, cfg.width, cfg.aggregation, vec![1], true))),
        Arch::Mlp => Net::Mlp(Mlp::new(od + ad, &cfg.critic_hidden, 1)),
    };
    let ctrl: Vec<[f32; 2]> = g.actions.iter().map(|a| a.ctrl_range.map(|x| x as f32)).collect();
    Sac::new(cfg.sac.clone(), actor, critic, &ctrl, rng)
}

/// The learner a fresh run of `cfg` starts from (initialised from the run's seed).
pub fn initial_learner(cfg: &TrainConfig, env: &Env) -> Sac {
    learner(cfg, env, &mut Pcg64::seed_from_u64(mix(cfg.seed, stream::INIT, 0)))
}
