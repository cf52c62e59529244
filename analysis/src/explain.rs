//! The thesis's Algorithm 4 on the runtime (`gnrel explain`): the policy's relevance averaged
//! over closed-loop episodes — heatmap, entity and joint importance with their spread over
//! episodes, the unexplained share — beside the runtime's severity; the typed `explain.json`
//! ([`ExplainReport`]), `heatmap.csv` and the two pictures.
use crate::{Error, Result};
use gnrel_models::controllers::ExplainedRuntime;
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::episodes::{Observer, fixed_seeds, run_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{End, Episode, Transition, mean_std};
use gnrel_runtime::Rule;
use gnrel_runtime::host::{HostAccumulator, HostPolicy};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `explain.json`'s schema name.
pub const SCHEMA: &str = "gnrel-explain";
/// Its version.
pub const SCHEMA_VERSION: u32 = 1;

/// `explain.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExplainReport {
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The blob, as given.
    pub policy: String,
    /// Gymnasium id.
    pub env: String,
    /// Episodes averaged over.
    pub episodes: usize,
    /// First seed (episode k: seed + k).
    pub seed: u64,
    /// The ε in force.
    pub epsilon: f64,
    /// Mean return.
    pub return_mean: f64,
    /// Its (population) standard deviation.
    pub return_std: f64,
    /// Actuator names (heatmap rows).
    pub actions: Vec<String>,
    /// Component names (heatmap columns).
    pub components: Vec<String>,
    /// Mean relevance, each action row divided by its largest |value|.
    pub heatmap: Vec<Vec<f64>>,
    /// The thesis's read-outs with their spread over episodes.
    pub thesis: ThesisImportance,
    /// The runtime's severity scores with their spread over episodes.
    pub severity: SeverityScores,
    /// |absorbed| / |μ|: the share of relevance biases and the stabiliser take.
    pub unexplained_share: Unexplained,
    /// The runtime's assessment of every lost sensor and blocked actuator with these episodes'
    /// relevance (`Policy::assess`; absent in reports written before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assessment: Option<crate::assessment::AssessmentRecord>,
}

/// `thesis`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThesisImportance {
    /// Per component.
    pub entity_importance: Vec<f64>,
    /// Its standard deviation over episodes.
    pub entity_importance_std: Vec<f64>,
    /// Per action.
    pub joint_importance: Vec<f64>,
    /// Its standard deviation over episodes.
    pub joint_importance_std: Vec<f64>,
}

/// `severity`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeverityScores {
    /// Per component.
    pub sensor: Vec<f64>,
    /// Its standard deviation over episodes.
    pub sensor_std: Vec<f64>,
    /// Per action.
    pub actuator: Vec<f64>,
    /// Its standard deviation over episodes.
    pub actuator_std: Vec<f64>,
}

/// `unexplained_share`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unexplained {
    /// Per action.
    pub per_action: Vec<f64>,
    /// Over every action.
    pub all: f64,
}

/// One episode's read-outs.
#[derive(Default)]
struct EpisodeReadout {
    entity: Vec<f64>,
    joint: Vec<f64>,
    sensor: Vec<f64>,
    actuator: Vec<f64>,
}

/// One episode as the report needs it: every step's relevance matrix (`actions × components`,
/// row-major), μ and absorbed relevance per action, and at its end the controller's own
/// accumulator read out. Episodes are recorded on any thread and replayed in episode order, so
/// the run's sums are added in the same order as on one thread, bit for bit.
struct Recorder {
    actions: usize,
    components: usize,
    relevance: Vec<f32>,
    mu: Vec<f32>,
    absorbed: Vec<f32>,
    readout: Option<EpisodeReadout>,
}

impl<'b> Observer<ExplainedRuntime<'b>> for Recorder {
    type Error = Error;
    /// The episode's own read-outs, from the controller's accumulator (reset for the next).
    fn end(&mut self, _: usize, ctl: &mut ExplainedRuntime<'b>, ep: &Episode) -> Result<()> {
        let acc = ctl.take_accumulator();
        // A diverged episode fails the whole report (below); it has nothing to read out.
        if matches!(ep.end, End::Diverged(_)) {
            return Ok(());
        }
        let r = acc.readout()?;
        self.readout = Some(EpisodeReadout {
            entity: widen(r.entity_importance()),
            joint: widen(r.joint_importance()),
            sensor: widen(r.sensor_scores()),
            actuator: widen(r.actuator_scores()),
        });
        Ok(())
    }
    fn step(&mut self, _: usize, ctl: &mut ExplainedRuntime<'b>, _: &Transition<'_>) -> Result<()> {
        let rel = ctl.relevance();
        for a in 0..self.actions {
            self.relevance.extend((0..self.components).map(|c| rel.get(a, c)));
            self.mu.push(rel.mu(a));
            self.absorbed.push(rel.absorbed_bias(a) + rel.absorbed_stabilizer(a));
        }
        Ok(())
    }
}

/// Means and standard deviations over episodes, element by element.
fn spread(rows: &[&Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = rows.first().map_or(0, |r| r.len());
    (0..n).map(|i| mean_std(&rows.iter().map(|r| r[i]).collect::<Vec<_>>())).unzip()
}

fn widen(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}

/// Episode `seed` of `policy` on `robot` (an environment made as the run's first episode's,
/// `first`, then reseeded: what one thread running every episode in turn would see), explained
/// at every step with `rule`.
fn record(policy: &HostPolicy<'_>, robot: &Robot, first: u64, seed: u64, rule: Rule) -> Result<(Recorder, Episode)> {
    let (actions, components) = (policy.actions().len(), policy.components().len());
    let mut env = FaultyEnv::nominal(Env::new(robot, first)?);
    let mut ctl = ExplainedRuntime::new(policy.clone(), rule);
    let mut rec = Recorder { actions, components, relevance: Vec::new(), mu: Vec::new(), absorbed: Vec::new(), readout: None };
    let mut eps = run_episodes::<_, _, Error>(&mut env, &mut ctl, [seed], MAX_EPISODE_STEPS, &mut rec)?;
    let ep = eps.pop().ok_or_else(|| Error::BadInput("an episode run returned no episode".into()))?;
    Ok((rec, ep))
}

/// Episodes each thread runs before they are replayed into the run's sums.
const EPISODES_PER_THREAD: usize = 16;

/// Runs `episodes` episodes of `policy` (named `name`) on the runtime, explaining every step
/// with `rule`, on `threads` threads, and reads them out. The report is byte-identical whatever
/// the number of threads: each episode is a pure function of its seed, and the whole run's
/// accumulator and sums are added in episode and step order once each few episodes have run.
pub fn explain(
    policy: &HostPolicy<'_>,
    name: &str,
    robot: &Robot,
    (episodes, seed): (usize, u64),
    rule: Rule,
    threads: usize,
) -> Result<ExplainReport> {
    let (comps, acts) = (policy.components(), policy.actions());
    let (na, nc) = (acts.len(), comps.len());
    let seeds: Vec<u64> = fixed_seeds(seed, episodes).collect();
    let mut all = Box::new(HostAccumulator::new());
    let (mut abs_mu, mut abs_absorbed) = (vec![0.0f64; na], vec![0.0f64; na]);
    let mut readouts = Vec::with_capacity(episodes);
    let mut returns = Vec::with_capacity(episodes);
    // A few episodes per thread at a time, replayed before the next: what is held is a few
    // episodes' steps, whatever `episodes` is.
    for chunk in seeds.chunks(EPISODES_PER_THREAD * threads.max(1)) {
        for (rec, ep) in crate::par::map(chunk, threads, |&s| record(policy, robot, seed, s, rule))? {
            for (t, rel) in rec.relevance.chunks_exact((na * nc).max(1)).enumerate() {
                all.add_values(na, nc, |a, c| rel[a * nc + c]);
                for i in 0..na {
                    abs_mu[i] += f64::from(rec.mu[t * na + i]).abs();
                    abs_absorbed[i] += f64::from(rec.absorbed[t * na + i]).abs();
                }
            }
            readouts.extend(rec.readout);
            returns.push(ep.into_return()?);
        }
    }
    let r = all.readout()?;
    let heatmap: Vec<Vec<f64>> = (0..na).map(|i| (0..comps.len()).map(|c| f64::from(r.heat(i, c))).collect()).collect();
    let pick = |f: fn(&EpisodeReadout) -> &Vec<f64>| spread(&readouts.iter().map(f).collect::<Vec<_>>());
    let (entity, entity_sd) = pick(|p| &p.entity);
    let (joint, joint_sd) = pick(|p| &p.joint);
    let (sensor, sensor_sd) = pick(|p| &p.sensor);
    let (actuator, actuator_sd) = pick(|p| &p.actuator);
    let per_action: Vec<f64> = abs_absorbed.iter().zip(&abs_mu).map(|(b, m)| b / m.max(1e-12)).collect();
    let all_share = abs_absorbed.iter().sum::<f64>() / abs_mu.iter().sum::<f64>().max(1e-12);
    let (return_mean, return_std) = mean_std(&returns);
    let graph = gnrel_models::RobotGraph::for_robot(robot)?;
    let assessment = crate::assessment::assess(policy, &graph, &crate::assessment::thesis_faults(&graph), Some(&all))?;
    Ok(ExplainReport {
        schema: SCHEMA.into(),
        schema_version: SCHEMA_VERSION,
        policy: name.to_owned(),
        env: robot.id().to_owned(),
        episodes,
        seed,
        epsilon: f64::from(rule.epsilon_in_force(policy.epsilon()).unwrap_or(f32::NAN)),
        return_mean,
        return_std,
        actions: acts.iter().map(|a| a.actuator.to_owned()).collect(),
        components: comps.iter().map(|c| (*c).to_owned()).collect(),
        heatmap,
        thesis: ThesisImportance {
            entity_importance: entity,
            entity_importance_std: entity_sd,
            joint_importance: joint,
            joint_importance_std: joint_sd,
        },
        severity: SeverityScores { sensor, sensor_std: sensor_sd, actuator, actuator_std: actuator_sd },
        unexplained_share: Unexplained { per_action, all: all_share },
        assessment: Some(assessment),
    })
}

impl ExplainReport {
    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// `heatmap.csv`: one line per action, one column per component.
    pub fn heatmap_csv(&self) -> String {
        let mut csv = format!("action,{}\n", self.components.join(","));
        for (i, row) in self.heatmap.iter().enumerate() {
            csv += &format!("{},{}\n", self.actions[i], row.iter().map(|v| format!("{v:.5}")).collect::<Vec<_>>().join(","));
        }
        csv
    }

    /// Draws `heatmap.png` into `path`.
    pub fn draw_heatmap(&self, path: &Path) -> Result<()> {
        let title = format!(
            "{} relevance heatmap: ε-LRP (ε = {}), mean over {} episodes, each action row / its max",
            self.env, self.epsilon as f32, self.episodes
        );
        let note = format!(
            "unexplained share |absorbed| / |μ| (biases and stabiliser): {:.0} % of all relevance",
            100.0 * self.unexplained_share.all
        );
        let (rows, cols): (Vec<&str>, Vec<&str>) =
            (self.actions.iter().map(String::as_str).collect(), self.components.iter().map(String::as_str).collect());
        gnrel_plot::heatmap(path, &title, &rows, &cols, &self.heatmap, &note).map_err(|e| Error::plot(path, e))
    }

    /// Draws `importance.png` into `path`: entity and joint importance beside the severity, ±1
    /// standard deviation over episodes.
    pub fn draw_importance(&self, path: &Path) -> Result<()> {
        let (t, s) = (&self.thesis, &self.severity);
        let groups = vec![
            (
                "sensor faults: entity importance (thesis) and severity (share of |R|)",
                self.components.clone(),
                vec![
                    ("thesis: entity importance", t.entity_importance.clone(), t.entity_importance_std.clone()),
                    ("severity", s.sensor.clone(), s.sensor_std.clone()),
                ],
            ),
            (
                "actuator faults: joint importance (thesis) and severity",
                self.actions.clone(),
                vec![
                    ("thesis: joint importance", t.joint_importance.clone(), t.joint_importance_std.clone()),
                    ("severity", s.actuator.clone(), s.actuator_std.clone()),
                ],
            ),
        ];
        gnrel_plot::bars(
            path,
            &format!("{}: importance over {} episodes (±1 sd)", self.env, self.episodes),
            "importance / share of |R|",
            &groups,
        )
        .map_err(|e| Error::plot(path, e))
    }
}
