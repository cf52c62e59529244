//! A rendered clip of a run, as `gnrel demo --clip FILE.mp4 --gif FILE.gif` writes it: the robot
//! drawn by MuJoCo's own offscreen renderer (an EGL context, headless), each component's
//! bodies coloured by its share of the step's relevance, and the detector's story — the
//! injected fault's onset, the alarm with the isolated component, its mode and its assessment —
//! written on the frame from the step it is told; the frames are piped to ffmpeg, which writes
//! the MP4 and the GIF.
//!
//! * [`Scene`] owns the renderer and a copy of the robot's compiled model, and draws one state:
//!   a `qpos` and a heat per component.
//! * [`Clip`] records what each frame shows while the episode runs (the state, the smoothed
//!   relevance shares, the story so far) and [`Clip::encode`] draws and encodes the frames
//!   afterwards.
//!
//! A machine without an OpenGL back-end gets [`RenderError::NoGl`] from [`Scene::new`], before
//! any episode runs.
mod clip;
mod scene;

pub use clip::{Clip, Encoding};
pub use scene::{Scene, heat_colour};

use std::path::PathBuf;

/// The ffmpeg that encodes clips when none is given: `$GNREL_FFMPEG` at run time if set, else
/// the one baked in at build time (`.mujoco/bin/ffmpeg`, set-up's link to the pinned
/// imageio-ffmpeg wheel's static build) if it is there, else `ffmpeg` on the `PATH`.
pub fn default_ffmpeg() -> PathBuf {
    std::env::var_os("GNREL_FFMPEG")
        .map(PathBuf::from)
        .or_else(|| option_env!("GNREL_FFMPEG").map(PathBuf::from).filter(|p| p.is_file()))
        .unwrap_or_else(|| PathBuf::from("ffmpeg"))
}

/// Refuses an ffmpeg that does not run (`ffmpeg -version`), before an episode is recorded for it.
pub fn check_ffmpeg(ffmpeg: &std::path::Path) -> Result<(), RenderError> {
    let fail = |message: String| RenderError::Ffmpeg { path: ffmpeg.to_owned(), message };
    let out = std::process::Command::new(ffmpeg).arg("-version").stdin(std::process::Stdio::null()).output().map_err(|e| {
        fail(format!("could not be started: {e} (scripts/setup.sh links imageio-ffmpeg's as .mujoco/bin/ffmpeg; or give --ffmpeg PATH)"))
    })?;
    match out.status.success() {
        true => Ok(()),
        false => Err(fail(format!("`-version` exited with {}", out.status))),
    }
}

/// What a clip needs before its episode runs: an ffmpeg that runs ([`check_ffmpeg`]) and a
/// `size` [`Scene`] of `model`, the robot of `graph` (an OpenGL context).
pub fn ready(
    model: &mujoco_rs::prelude::MjModel,
    graph: &gnrel_models::RobotGraph,
    size: (u32, u32),
    ffmpeg: &std::path::Path,
) -> Result<Scene, RenderError> {
    check_ffmpeg(ffmpeg)?;
    Scene::new(model, graph, size.0, size.1)
}

/// A clip's file name, checked by its extension (`mp4` or `gif`, as `ext`).
pub fn clip_name(text: &str, ext: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case(ext) => Ok(path),
        _ => Err(format!("'{text}' is not a name ending in .{ext}: this file is written as {}", ext.to_uppercase())),
    }
}

/// A frame size `WIDTHxHEIGHT`, each from 16 to 4096 pixels and even (H.264's 4:2:0).
pub fn frame_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{text}' is not a frame size WIDTHxHEIGHT (even numbers of pixels, 16 to 4096 each), e.g. 480x360");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    let fits = |v: u32| (16..=4096).contains(&v) && v.is_multiple_of(2);
    if fits(w) && fits(h) { Ok((w, h)) } else { Err(bad()) }
}

/// Why a clip could not be rendered or encoded.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No OpenGL context could be made for MuJoCo's offscreen renderer.
    #[error(
        "no OpenGL back-end for MuJoCo's offscreen renderer ({0}); install EGL with Mesa's software renderer (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri; scripts/setup.sh does when it can), or run without --clip/--gif"
    )]
    NoGl(String),
    /// The frame is larger than the model's offscreen buffer.
    #[error(
        "a {width}×{height} frame is larger than the model's offscreen buffer, {max_width}×{max_height} (the MJCF's <visual><global offwidth offheight>)"
    )]
    TooLarge {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
        /// The model's offscreen width.
        max_width: u32,
        /// The model's offscreen height.
        max_height: u32,
    },
    /// A frame's state does not fit the model.
    #[error(
        "a frame of {got} qpos values and {heat} component heats; the model has {want} qpos values and the robot {components} components"
    )]
    State {
        /// qpos values given.
        got: usize,
        /// The model's `nq`.
        want: usize,
        /// Heats given.
        heat: usize,
        /// The robot's components.
        components: usize,
    },
    /// MuJoCo's renderer or the overlay failed on a frame.
    #[error("rendering a frame: {0}")]
    Draw(String),
    /// The encoder could not be run or did not finish.
    #[error("ffmpeg ({path}): {message}")]
    Ffmpeg {
        /// The ffmpeg binary.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}
