//! `gnrel eval --policy FILE --episodes K --seed S [--fault F] [--shift SPEC] [--engine runtime|host]
//! [--json]`: per-episode returns, mean and std (`--shift`: and what the robot can tell, docs/faults.md).
//!
//! With `--fault`, it prints the runtime's assessment of the fault (`Policy::assess` from the
//! blob's fault table; `--json`: `assessment`) and, when the blob has a table, the loss these
//! episodes measured on the table's scale (`measured_loss`: 0 its nominal return, 1 its
//! random policy's) — the assessment checked on the episodes just run.
//!
//! `--engine runtime` (default) runs the blob on the no_std runtime; `--engine host` on the
//! f64 reference model built from the same blob. A corrupt, truncated or wrong-version blob
//! is refused with the runtime's typed error message and exit status 2.
use super::shared::{EngineArg, PolicyEpisodes, PolicyFile, goal_text, print_stdout, success_rate};
use anyhow::Result;
use gnrel_analysis::faults::Watched;
use gnrel_analysis::faults::report::Scale;
use gnrel_models::episodes::{Engine, blob_episodes, nominal_spread};
use gnrel_models::fault;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::mean_std;
use gnrel_models::shift::Shift;
use serde::Serialize;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    runs: PolicyEpisodes,
    /// Inject a fault: sensor:COMPONENT[:occluded|:stuck|:noisy=SIGMA|:bias=B] or
    /// actuator:ACTUATOR[:blocked|:weak=K|:stuck], with @STEP to start it at that step of each
    /// episode (docs/faults.md).
    #[arg(long)]
    fault: Option<String>,
    /// Run on a changed robot (a `gnrel faults --shift` spec; docs/faults.md, "Domain shift"). With
    /// a detector profile in the blob, the runtime's conditions monitor says whether it sees
    /// conditions other than the table's.
    #[arg(long, value_parser = Shift::parse)]
    shift: Option<Shift>,
    #[command(flatten)]
    engine: EngineArg,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// What `--json` prints.
#[derive(Serialize)]
struct EvalJson<'a> {
    policy: &'a str,
    env: &'a str,
    engine: &'a str,
    fault: Option<&'a str>,
    seed: u64,
    episodes: usize,
    returns: &'a [f64],
    mean: f64,
    std: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    success_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    successes: Option<Vec<Option<bool>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    assessment: Option<&'a gnrel_analysis::assessment::AssessedFault>,
    #[serde(skip_serializing_if = "Option::is_none")]
    measured_loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shift: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    conditions: Option<&'a [Watched]>,
}

pub fn run(args: Args, given: Option<&Robot>) -> Result<()> {
    args.runs.validate()?;
    let PolicyEpisodes { policy: path, episodes, seed } = &args.runs;
    let (episodes, seed) = (*episodes, *seed);
    let file = PolicyFile::read(path)?;
    let policy = file.parse()?;
    let name = path.display().to_string();
    let robot = super::shared::robot_of(&policy, &name, given)?;
    let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
    let fault = args.fault.as_deref().map(|f| fault::parse(f, &graph)).transpose()?;
    let fault_name = fault.map(|f| fault::describe(f, &graph));
    // Noisy and biased sensors are in units of each feature's spread over nominal episodes.
    let spread = match fault {
        Some(f) if f.needs_spread() => Some(nominal_spread(&policy, &robot, episodes, seed)?),
        _ => None,
    };
    let engine = args.engine.engine();
    let conditions = match args.shift.clone() {
        Some(s) => gnrel_analysis::faults::Conditions::shifted(&policy, &robot, s, episodes, seed)?,
        None => gnrel_analysis::faults::Conditions::nominal(&robot),
    };
    let (outcomes, monitor) = match (engine, fault, &args.shift, policy.detector()) {
        (Engine::Runtime, None, Some(_), Some(_)) => conditions.watched(&policy, episodes, seed).map(|(o, w)| (o, Some(w)))?,
        _ => (blob_episodes(&policy, conditions.env(seed, fault, spread)?, engine, episodes, seed)?, None),
    };
    let returns: Vec<f64> = outcomes.iter().map(|e| e.0).collect();
    let rate = success_rate(&outcomes);
    let (mean, std) = mean_std(&returns);
    let assessed = fault.map(|f| gnrel_analysis::assessment::assess(&policy, &graph, &[f], None)).transpose()?;
    let measured_loss = policy.fault_table().filter(|_| fault.is_some()).map(|t| {
        let scale = Scale { nominal: f64::from(t.nominal_return()), nominal_ci95: 0.0, random: f64::from(t.random_return()) };
        scale.loss(mean)
    });
    if args.json {
        let out = EvalJson {
            policy: &name,
            env: robot.id(),
            engine: engine.name(),
            fault: fault_name.as_deref(),
            seed,
            episodes: returns.len(),
            returns: &returns,
            mean,
            std,
            success_rate: rate,
            successes: rate.map(|_| outcomes.iter().map(|e| e.1).collect()),
            assessment: assessed.as_ref().and_then(|a| a.faults.first()),
            measured_loss,
            shift: args.shift.as_ref().map(Shift::name),
            conditions: monitor.as_deref(),
        };
        print_stdout(&(serde_json::to_string_pretty(&out)? + "\n"))
    } else {
        let with_fault = fault_name.map(|f| format!(", fault {f}")).unwrap_or_default();
        let mut text = format!("{name} on {} ({} engine{with_fault}):\n", robot.id(), engine.name());
        for (k, (r, success)) in outcomes.iter().enumerate() {
            text += &format!("  episode {k} (seed {}): return {r:.2}{}\n", seed.wrapping_add(k as u64), goal_text(*success));
        }
        text += &format!("mean {mean:.2} ± {std:.2} over {} episodes", returns.len());
        if let Some(rate) = rate {
            let n = outcomes.iter().filter(|e| e.1 == Some(true)).count();
            text += &format!("; success {n}/{} ({:.0} %)", outcomes.len(), 100.0 * rate);
        }
        text += "\n";
        text += &monitor.map(|m| gnrel_analysis::readout::conditions_text(&m)).unwrap_or_default();
        if let Some(a) = &assessed {
            text += &a.text();
            if let Some(l) = measured_loss {
                text += &format!("these episodes' loss on the table's scale: {l:.3} ({})\n", gnrel_runtime::loss_level(l as f32).name());
                if let Some(onset) = fault.map(|f| f.onset).filter(|&s| s > 0) {
                    text += &format!("  (the fault started at step {onset}; the table's faults act from the first step)\n");
                }
            }
        }
        print_stdout(&text)
    }
}
