//! `gnrel demo`: the main job. Runs the shipped, trained HalfCheetah GN policy
//! (`policies/half_cheetah.gnrl`) closed-loop in MuJoCo on the no_std runtime, prints the
//! episode return, the relevance heatmap (thesis read-out) as a table and as a PNG it names,
//! the assessment of every lost sensor and blocked actuator (`Policy::assess`: the blob's
//! measured loss, its interval, level and source, and the drift of this run's relevance from
//! the table's conditions), then the relevance shares it is computed beside (a share, never a
//! second level).
//!
//! `--policy FILE.gnrl` runs another blob; `--policy random` a randomly initialised GN, and
//! every line of its output says so.
use super::shared::{BadInput, PolicyFile, bad_input, check_file_outputs, epsilon_rule, robot_arg};
use anyhow::{Context, Result};
use gnrel_analysis::detect::story::Story;
use gnrel_files::Staged;
use gnrel_models::controllers::{DetectedRuntime, ExplainedRuntime};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::{self, FaultyEnv};
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_models::rollout::run_episode;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::Aggregation;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy: a .gnrl blob (default: the shipped HalfCheetah policy), or `random`.
    #[arg(long)]
    policy: Option<String>,
    /// Environment of `--policy random` (default half-cheetah, or the --robot FILE's; a blob
    /// names its own).
    #[arg(long)]
    env: Option<String>,
    /// Environment steps (1..=1000: at most one episode).
    #[arg(long, default_value_t = MAX_EPISODE_STEPS)]
    steps: usize,
    /// Seed of the reset noise (and of the random initialisation).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hidden width of `--policy random`.
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// ε of the ε-rule (default: the blob's).
    #[arg(long)]
    epsilon: Option<f32>,
    /// Where to write the heatmap PNG (a name ending in .png).
    #[arg(long, default_value = "gnrel-heatmap.png", value_parser = gnrel_plot::png_name)]
    heatmap: PathBuf,
    /// Replace an existing heatmap PNG.
    #[arg(long)]
    force: bool,
    /// Inject a fault, usually mid-run: sensor:COMPONENT[:MODE][@STEP] or
    /// actuator:ACTUATOR[:MODE][@STEP] (docs/faults.md). The runtime's detector (the blob's
    /// profile) reports, step by step, the alarm, the isolated fault and its assessment.
    #[arg(long)]
    fault: Option<String>,
    /// Write a clip of the episode (MP4): MuJoCo's renderer, the components coloured by their
    /// relevance share, the detector's story on the frame (docs/render.md).
    #[arg(long, value_parser = |t: &str| gnrel_render::clip_name(t, "mp4"))]
    clip: Option<PathBuf>,
    /// Write the clip as a GIF too (or only), `--gif-width` pixels wide.
    #[arg(long, value_parser = |t: &str| gnrel_render::clip_name(t, "gif"))]
    gif: Option<PathBuf>,
    /// The clip's frame size, WIDTHxHEIGHT.
    #[arg(long, default_value = "480x360", value_parser = gnrel_render::frame_size)]
    clip_size: (u32, u32),
    /// The clip's first step (its frames from there to the episode's end).
    #[arg(long, default_value_t = 0)]
    clip_from: usize,
    /// The GIF's width in pixels (its height keeps the frame's shape).
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(16..=4096))]
    gif_width: u32,
    /// The ffmpeg that encodes the clip (default: set-up's, .mujoco/bin/ffmpeg).
    #[arg(long)]
    ffmpeg: Option<PathBuf>,
}

/// The shipped HalfCheetah policy.
pub fn shipped_half_cheetah() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("policies").join("half_cheetah.gnrl")
}

/// The blob to run, its label on every line, and its name.
fn policy_file(args: &Args, given: Option<&Robot>) -> Result<(PolicyFile, &'static str, String)> {
    match args.policy.as_deref() {
        Some("random") => {
            let robot = robot_arg(args.env.as_deref(), given)?.unwrap_or(BuiltIn::HalfCheetah.robot());
            if !(1..=256).contains(&args.width) {
                bad_input!("--width must be in 1..=256, got {}", args.width);
            }
            let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
            let weights = PolicyWeights::random(graph.topology(), args.width, Aggregation::Sum, args.seed);
            let name = format!("random GN width {}", args.width);
            Ok((PolicyFile::from_bytes(&name, weights.to_blob()?), " [RANDOMLY INITIALISED policy, untrained]", name))
        }
        other => {
            if let Some(env) = &args.env {
                bad_input!("--env {env} applies to --policy random only: a blob names its own robot");
            }
            if other.is_none()
                && let Some(r) = robot_arg(None, given)?
            {
                bad_input!(
                    "the shipped demo policy is HalfCheetah's; give --policy FILE (a blob of {}) or --policy random with --robot",
                    r.id()
                );
            }
            let path = other.map_or_else(shipped_half_cheetah, PathBuf::from);
            Ok((PolicyFile::read(&path)?, "", path.display().to_string()))
        }
    }
}

pub fn run(args: Args, given: Option<&Robot>) -> Result<()> {
    let rule = epsilon_rule(args.epsilon)?;
    if !(1..=MAX_EPISODE_STEPS).contains(&args.steps) {
        bad_input!("--steps must be in 1..={MAX_EPISODE_STEPS} (one episode), got {}", args.steps);
    }
    let (file, label, name) = policy_file(&args, given)?;
    let clips = [("--clip", args.clip.as_deref()), ("--gif", args.gif.as_deref())];
    if (args.clip.is_some() || args.gif.is_some()) && args.clip_from >= args.steps {
        bad_input!("--clip-from {} is not before the run's end (--steps {})", args.clip_from, args.steps);
    }
    let outputs: Vec<_> =
        [("--heatmap", Some(args.heatmap.as_path()))].into_iter().chain(clips).filter_map(|(f, p)| Some((f, p?))).collect();
    let _locked = check_file_outputs(&[&file.path], &outputs, args.force)?;
    // Staged now, so that a place a file cannot be written fails before the run.
    let png = Staged::new(&args.heatmap)?;
    let [mp4, gif] = clips.map(|(_, p)| p.map(Staged::new).transpose());
    let (mp4, gif) = (mp4?, gif?);
    let policy = file.parse().context("the runtime refused the blob")?;
    let robot = super::shared::robot_of(&policy, &name, given)?;
    let (d, agg) = (policy.dims(), policy.aggregation().name());
    println!("gnrel demo: {} — {name} (GN width {}, {agg} aggregation) on the no_std runtime{label}", robot.id(), d.width);

    let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
    let fault = args.fault.as_deref().map(|f| fault::parse(f, &graph)).transpose()?;
    let spread = match fault {
        Some(f) if f.needs_spread() => Some(gnrel_models::episodes::nominal_spread(&policy, &robot, 1, args.seed)?),
        _ => None,
    };
    let mut env = FaultyEnv::new(Env::new(&robot, args.seed)?, fault, spread)?;
    // The renderer is made before the run: a machine without OpenGL or ffmpeg is refused first.
    let ffmpeg = args.ffmpeg.clone().unwrap_or_else(gnrel_render::default_ffmpeg);
    let ready = || gnrel_render::ready(env.inner().model(), &graph, args.clip_size, &ffmpeg);
    let mut scene = (mp4.is_some() || gif.is_some()).then(ready).transpose().map_err(|e| BadInput(e.to_string()))?;
    let names = graph.components.iter().map(|c| c.name.clone()).collect();
    let title = format!("{} · {}", robot.id(), file.path.file_name().map_or(name.clone(), |f| f.to_string_lossy().into()));
    let mut clip = scene.is_some().then(|| gnrel_render::Clip::new(title, names, env.inner().dt(), args.clip_from));
    let (ep, acc) = match policy.detector() {
        Some(_) => {
            let mut ctl = DetectedRuntime::new(policy.clone(), policy.clone(), rule)?;
            let mut log = Story::default();
            let ep = run_episode(&mut env, &mut ctl, args.steps, |ctl, tr| -> Result<()> {
                log.step(&policy, &graph, fault, tr.t, ctl.status());
                if let Some(c) = clip.as_mut() {
                    c.record(tr.t, tr.qpos, ctl.explained().relevance(), log.told());
                }
                Ok(())
            })?;
            print!("{}", log.finish(&graph, fault, ep.steps));
            (ep, ctl.explained_mut().take_accumulator())
        }
        None => {
            if fault.is_some() {
                println!(
                    "detector: {name} has no detector profile (gnrel calibrate --detector writes one); the fault is injected, not detected"
                );
            }
            let mut ctl = ExplainedRuntime::new(policy.clone(), rule);
            let ep = run_episode(&mut env, &mut ctl, args.steps, |ctl, tr| {
                if let Some(c) = clip.as_mut() {
                    c.record(tr.t, tr.qpos, ctl.relevance(), "");
                }
                Ok::<(), anyhow::Error>(())
            })?;
            (ep, ctl.take_accumulator())
        }
    };
    let success = super::shared::goal_text(ep.success);
    let (steps, ret) = (ep.steps, ep.into_return()?);
    println!("episode: {steps} steps, return {ret:.2}{success}{label}");
    print!("{}", gnrel_analysis::readout::heatmap_text(&policy, &acc)?);
    let assessed = gnrel_analysis::assessment::assess(&policy, &graph, &gnrel_analysis::assessment::thesis_faults(&graph), Some(&acc))?;
    print!("\n{}", assessed.text());
    let calibration = gnrel_analysis::readout::calibration(&file.path, policy.thresholds());
    print!("{}", gnrel_analysis::readout::shares_text(&policy, &acc, calibration.as_ref(), label)?);
    let title = format!("{} relevance heatmap (ε-LRP, {steps} steps; row / max |R|){label}", robot.id());
    gnrel_analysis::readout::heatmap_png(png.tmp_path(), &title, &policy, &acc)
        .map_err(|e| anyhow::anyhow!("{}: the heatmap PNG could not be written: {e}", args.heatmap.display()))?;
    png.commit()?;
    println!("\nheatmap PNG: {}{label}", args.heatmap.display());
    if let (Some(clip), Some(scene)) = (clip, scene.as_mut()) {
        let (m, g) = (mp4.as_ref().map(|s| s.tmp_path()), gif.as_ref().map(|s| (s.tmp_path(), args.gif_width)));
        let n = clip.encode(scene, &gnrel_render::Encoding { ffmpeg: &ffmpeg, mp4: m, gif: g })?;
        gnrel_files::commit_all(mp4.into_iter().chain(gif).collect())?;
        let written = clips.iter().filter_map(|(_, p)| p.map(|p| p.display().to_string())).collect::<Vec<_>>().join(", ");
        let (w, h) = args.clip_size;
        println!("clip: {n} frames, {w}×{h} at {:.1} fps (real time) → {written}{label}", clip.fps());
    }
    Ok(())
}
