//! The one harness for "K fixed-seed episodes, observed per step": [`run_episodes`].
//!
//! Every command that runs a policy for several episodes — `eval`, `export`'s evaluation on
//! the written blob, `faults` (nominal run, every fault, the nominal spread), `explain`, and the
//! trainer's periodic evaluations — is a call of it: episode `k` resets with the `k`-th seed,
//! runs [`run_episode`], and an [`Observer`] sees every step and every episode's end. On top of
//! it: [`blob_episodes`] (a blob on the runtime or the reference model, under an optional
//! fault) and [`nominal_spread`] (the unit of noisy and biased sensors).
use crate::controllers::HostRuntime;
use crate::env::{Env, MAX_EPISODE_STEPS};
use crate::error::Error;
use crate::fault::FaultyEnv;
use crate::robot::Robot;
use crate::rollout::{Controller, Episode, Moments, Transition, run_episode};
use gnrel_reference::GnPolicy;
use gnrel_runtime::host::HostPolicy;

/// What a caller watches over [`run_episodes`]: every step of episode `k` and its end.
pub trait Observer<C> {
    /// Why the observer stops the run.
    type Error;
    /// Called after every step of episode `episode` with the controller that took it.
    fn step(&mut self, episode: usize, ctl: &mut C, tr: &Transition<'_>) -> Result<(), Self::Error>;
    /// Called when episode `episode` has ended (after its last step), with the controller (a
    /// per-episode read-out of its state).
    fn end(&mut self, _episode: usize, _ctl: &mut C, _ep: &Episode) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// An observer that watches nothing: the episodes' outcomes alone.
pub struct Unobserved;

impl<C> Observer<C> for Unobserved {
    type Error = Error;
    fn step(&mut self, _: usize, _: &mut C, _: &Transition<'_>) -> Result<(), Error> {
        Ok(())
    }
}

/// An observer of steps only, from a closure `(episode, controller, transition)`.
pub struct OnStep<F>(pub F);

impl<C, E, F: FnMut(usize, &mut C, &Transition<'_>) -> Result<(), E>> Observer<C> for OnStep<F> {
    type Error = E;
    fn step(&mut self, episode: usize, ctl: &mut C, tr: &Transition<'_>) -> Result<(), E> {
        (self.0)(episode, ctl, tr)
    }
}

/// The reset seeds of `count` episodes from `first`: episode `k` uses `first + k` (wrapping),
/// the convention of every command's `--seed`.
pub fn fixed_seeds(first: u64, count: usize) -> impl Iterator<Item = u64> {
    (0..count as u64).map(move |k| first.wrapping_add(k))
}

/// Runs one episode per seed of `seeds` (each of at most `max_steps` steps) of `ctl` on `env`
/// (reseeded before each: reset noise and sensor noise), `observer` seeing every step and
/// end; returns every episode in order. A diverged episode is returned as such
/// ([`crate::End::Diverged`]): whether that is a failure is the caller's choice.
pub fn run_episodes<C, O, E>(
    env: &mut FaultyEnv,
    ctl: &mut C,
    seeds: impl IntoIterator<Item = u64>,
    max_steps: usize,
    observer: &mut O,
) -> Result<Vec<Episode>, E>
where
    C: Controller,
    O: Observer<C>,
    E: From<C::Error> + From<Error> + From<O::Error>,
{
    let mut episodes = Vec::new();
    for (k, seed) in seeds.into_iter().enumerate() {
        env.reseed(seed);
        let ep = run_episode(env, ctl, max_steps, |c, tr| observer.step(k, c, tr).map_err(E::from))?;
        observer.end(k, ctl, &ep)?;
        episodes.push(ep);
    }
    Ok(episodes)
}

pub use gnrel_reference::Engine;

/// One episode's return and final success (goal-conditioned tasks, else `None`).
pub type Outcome = (f64, Option<bool>);

/// Each episode's return and final success: a diverged episode is an error.
pub fn outcomes(episodes: Vec<Episode>) -> Result<Vec<Outcome>, Error> {
    episodes
        .into_iter()
        .map(|ep| {
            let success = ep.success;
            Ok((ep.into_return()?, success))
        })
        .collect()
}

/// Fixed-seed episodes ([`fixed_seeds`]`(seed, episodes)`) of `policy` on the runtime in `env`,
/// whole (how each ended, too).
pub fn runtime_episodes(policy: &HostPolicy<'_>, env: &mut FaultyEnv, episodes: usize, seed: u64) -> Result<Vec<Episode>, Error> {
    run_episodes(env, &mut HostRuntime::new(policy.clone()), fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut Unobserved)
}

/// The outcomes of fixed-seed episodes ([`fixed_seeds`]`(seed, episodes)`) of `policy` on
/// `engine`, under an optional fault (`env` says which, with its spread): a diverged episode
/// is an error.
pub fn blob_episodes(policy: &HostPolicy<'_>, env: FaultyEnv, engine: Engine, episodes: usize, seed: u64) -> Result<Vec<Outcome>, Error> {
    let mut env = env;
    let run = match engine {
        Engine::Runtime => runtime_episodes(policy, &mut env, episodes, seed),
        Engine::Host => {
            run_episodes(&mut env, &mut GnPolicy::from_runtime(policy), fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut Unobserved)
        }
    };
    outcomes(run?)
}

/// The outcomes of fixed-seed episodes of a uniformly random policy on `env` (the actions
/// seeded by `seed`): the loss scale's 1 (a fault that costs as much as acting at random).
pub fn random_episodes(env: FaultyEnv, episodes: usize, seed: u64) -> Result<Vec<Outcome>, Error> {
    let mut ctl = crate::controllers::RandomController::new(env.inner().graph(), seed);
    let mut env = env;
    outcomes(run_episodes::<_, _, Error>(&mut env, &mut ctl, fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut Unobserved)?)
}

/// Each observation feature's nominal spread: its standard deviation over `episodes` fault-free
/// episodes of `policy` on the runtime (seeds [`fixed_seeds`]`(seed, episodes)`), the unit of
/// noisy and biased sensor faults.
pub fn nominal_spread(policy: &HostPolicy<'_>, robot: &Robot, episodes: usize, seed: u64) -> Result<Vec<f64>, Error> {
    let mut env = FaultyEnv::nominal(Env::new(robot, seed)?);
    let mut moments = Moments::default();
    let mut ctl = HostRuntime::new(policy.clone());
    let mut watch = OnStep(|_, _: &mut HostRuntime<'_>, tr: &Transition<'_>| -> Result<(), Error> {
        moments.add(tr.obs);
        Ok(())
    });
    for ep in run_episodes::<_, _, Error>(&mut env, &mut ctl, fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut watch)? {
        ep.into_return()?;
    }
    Ok(moments.std())
}
