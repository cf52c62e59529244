//! What each frame of a clip shows, recorded as the episode runs, and the frames drawn and
//! piped to ffmpeg afterwards.
use crate::{RenderError, Scene, heat_colour};
use gnrel_runtime::Relevance;
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

/// The frame rate a clip aims at: every `round(1 / (dt · 30))`-th step is a frame, so that the
/// clip plays in real time at about 30 frames per second (HalfCheetah and the Go1, 20 Hz: every
/// step; Walker2d, 125 Hz: every fourth).
const TARGET_FPS: f64 = 30.0;
/// Memory of the relevance shares a frame colours by (exponential, per step): a step's shares
/// flicker with its action; the clip shows their last few steps.
const SMOOTHING: f32 = 0.7;
/// The story's events a frame keeps (its last ones), and the lines it shows of them once
/// wrapped to the frame's width (the last ones).
const STORY_LINES: usize = 3;
const SHOWN_LINES: usize = 4;
/// The components the bar panel lists (the largest shares).
const BARS: usize = 5;

/// One frame: the step, the robot's state, the smoothed shares, the story's last lines.
struct Frame {
    t: usize,
    qpos: Vec<f64>,
    shares: Vec<f32>,
    story: Vec<String>,
}

/// What the encoder writes: an MP4 (H.264) and a GIF (its width, a palette of the clip's
/// colours), each to a path (a staged file's).
pub struct Encoding<'a> {
    /// The ffmpeg binary.
    pub ffmpeg: &'a Path,
    /// Where the MP4 goes.
    pub mp4: Option<&'a Path>,
    /// Where the GIF goes, and its width (its frame rate at most 15).
    pub gif: Option<(&'a Path, u32)>,
}

/// A clip being recorded: a title, the components' names, the control period.
pub struct Clip {
    title: String,
    names: Vec<String>,
    dt: f64,
    every: usize,
    from: usize,
    smooth: Vec<f32>,
    frames: Vec<Frame>,
}

impl Clip {
    /// A clip titled `title` (the robot, the policy) of a robot with components `names`, run at
    /// control period `dt` seconds, its frames from step `from` on.
    pub fn new(title: String, names: Vec<String>, dt: f64, from: usize) -> Self {
        let every = if dt.is_finite() && dt > 0.0 { (1.0 / (dt * TARGET_FPS)).round().max(1.0) as usize } else { 1 };
        let smooth = vec![0.0; names.len()];
        Clip { title, names, dt, every, from, smooth, frames: Vec::new() }
    }

    /// Frames per second of the clip (real time).
    pub fn fps(&self) -> f64 {
        1.0 / (self.dt * self.every as f64)
    }

    /// Frames recorded.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Step `t`: the robot at `qpos` (before the step), the relevance of its action `rel` (a
    /// frame colours by each component's share, [`Relevance::shares_into`], smoothed), the
    /// detector's story told so far (`gnrel_analysis`'s `Story::told`).
    pub fn record<const N: usize, const E: usize, const F: usize, const A: usize>(
        &mut self,
        t: usize,
        qpos: &[f64],
        rel: &Relevance<N, E, F, A>,
        story: &str,
    ) {
        let mut shares = vec![0.0; self.names.len()];
        rel.shares_into(&mut shares);
        for (s, x) in self.smooth.iter_mut().zip(&shares) {
            *s = if t == 0 { *x } else { SMOOTHING * *s + (1.0 - SMOOTHING) * x };
        }
        if t >= self.from && (t - self.from).is_multiple_of(self.every) {
            let lines: Vec<&str> = story.lines().map(str::trim).filter(|l| l.starts_with("step ")).collect();
            let story = lines[lines.len().saturating_sub(STORY_LINES)..].iter().map(|l| (*l).to_owned()).collect();
            self.frames.push(Frame { t, qpos: qpos.to_vec(), shares: self.smooth.clone(), story });
        }
    }

    /// Draws every frame with `scene` and pipes it to ffmpeg, which writes what `out` asks for;
    /// the number of frames written.
    pub fn encode(&self, scene: &mut Scene, out: &Encoding<'_>) -> Result<usize, RenderError> {
        let fail = |message: String| RenderError::Ffmpeg { path: out.ffmpeg.to_owned(), message };
        if self.frames.is_empty() {
            return Err(RenderError::Draw(format!("no frame to encode: the episode ended before step {}", self.from)));
        }
        let (w, h) = scene.size();
        let fps = format!("{:.6}", self.fps());
        let mut args: Vec<String> =
            ["-hide_banner", "-loglevel", "error", "-nostdin", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"].map(String::from).into();
        args.extend(["-s".into(), format!("{w}x{h}"), "-framerate".into(), fps, "-i".into(), "-".into()]);
        if let Some(mp4) = out.mp4 {
            args.extend(
                ["-map", "0", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "23", "-movflags", "+faststart", "-f", "mp4"]
                    .map(String::from),
            );
            args.push(mp4.display().to_string());
        }
        if let Some((gif, width)) = out.gif {
            let rate = self.fps().min(15.0);
            let filter = format!(
                "fps={rate:.4},scale={width}:-2:flags=lanczos,split[a][b];[a]palettegen=max_colors=128:stats_mode=diff[p];[b][p]paletteuse=dither=bayer:bayer_scale=4"
            );
            args.extend(["-map".into(), "0".into(), "-vf".into(), filter, "-loop".into(), "0".into(), "-f".into(), "gif".into()]);
            args.push(gif.display().to_string());
        }
        let mut child = Command::new(out.ffmpeg)
            .args(&args)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| fail(format!("could not be started: {e} (scripts/setup.sh links imageio-ffmpeg's as .mujoco/bin/ffmpeg)")))?;
        let written = self.pipe(scene, child.stdin.take(), (w, h));
        let output = child.wait_with_output().map_err(|e| fail(format!("did not finish: {e}")))?;
        if !output.status.success() {
            let said = String::from_utf8_lossy(&output.stderr);
            return Err(fail(format!("exited with {}: {}", output.status, said.trim())));
        }
        written
    }

    /// Draws the frames into ffmpeg's input (closed at the end, or on an error).
    fn pipe(&self, scene: &mut Scene, stdin: Option<std::process::ChildStdin>, (w, h): (u32, u32)) -> Result<usize, RenderError> {
        let mut stdin = stdin.ok_or_else(|| RenderError::Draw("ffmpeg's input was not opened".into()))?;
        let mut buf = vec![0_u8; w as usize * h as usize * 3];
        for frame in &self.frames {
            let top = frame.shares.iter().copied().fold(0.0_f32, f32::max);
            let heat: Vec<f32> = frame.shares.iter().map(|s| if top > 0.0 { s / top } else { 0.0 }).collect();
            buf.copy_from_slice(scene.draw(&frame.qpos, &heat)?);
            self.overlay(&mut buf, (w, h), frame).map_err(|e| RenderError::Draw(format!("the overlay: {e}")))?;
            stdin.write_all(&buf).map_err(|e| RenderError::Draw(format!("writing to ffmpeg: {e}")))?;
        }
        Ok(self.frames.len())
    }

    /// The caption band (title, step, time; the story's last lines) and the bars of the largest
    /// shares, drawn on `buf`.
    fn overlay(&self, buf: &mut [u8], (w, h): (u32, u32), frame: &Frame) -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        let text = gnrel_plot::font_available();
        let size = (f64::from(h) / 24.0).clamp(10.0, 22.0);
        let line = (size * 1.25) as i32;
        let story_font = ("sans-serif", size * 0.9).into_font();
        let mut lines = Vec::new();
        if text {
            for l in &frame.story {
                let colour = if l.contains("ALARM") || l.contains("revised") { RGBColor(255, 90, 80) } else { RGBColor(255, 190, 70) };
                for part in wrap(&root, l, &story_font, w.saturating_sub(12))? {
                    lines.push((part, colour));
                }
            }
            lines.drain(..lines.len().saturating_sub(SHOWN_LINES));
        }
        let band = line * (1 + lines.len() as i32) + 6;
        root.draw(&Rectangle::new([(0, 0), (w as i32, band)], BLACK.mix(0.55).filled()))?;
        if text {
            let head = format!("{} · step {} · {:.2} s", self.title, frame.t, frame.t as f64 * self.dt);
            root.draw(&Text::new(head, (6, 3), ("sans-serif", size).into_font().color(&WHITE)))?;
            for (i, (l, colour)) in lines.into_iter().enumerate() {
                root.draw(&Text::new(l, (6, 3 + line * (1 + i as i32)), story_font.clone().color(&colour)))?;
            }
        }
        // The largest shares, bottom left: a bar in its component's colour and the share.
        let mut order: Vec<usize> = (0..frame.shares.len()).collect();
        order.sort_by(|&a, &b| frame.shares[b].total_cmp(&frame.shares[a]));
        let top = frame.shares.iter().copied().fold(0.0_f32, f32::max);
        let (bar_h, full) = (line - 4, (f64::from(w) * 0.22) as i32);
        let rows = order.len().min(BARS) as i32;
        let y0 = h as i32 - rows * line - 8;
        let x0 = (f64::from(w) * 0.22) as i32;
        root.draw(&Rectangle::new([(0, y0 - 4), (x0 + full + 60, h as i32)], BLACK.mix(0.45).filled()))?;
        for (k, &c) in order.iter().take(BARS).enumerate() {
            let y = y0 + k as i32 * line;
            let [r, g, b] = heat_colour(if top > 0.0 { frame.shares[c] / top } else { 0.0 });
            let colour = RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8);
            let len = if top > 0.0 { (full as f32 * frame.shares[c] / top) as i32 } else { 0 };
            root.draw(&Rectangle::new([(x0, y), (x0 + len.max(1), y + bar_h)], colour.filled()))?;
            if text {
                let font = ("sans-serif", size * 0.85).into_font().color(&WHITE);
                let name: String = self.names[c].chars().take(14).collect();
                root.draw(&Text::new(name, (4, y), font.clone()))?;
                root.draw(&Text::new(format!("{:.0} %", 100.0 * frame.shares[c]), (x0 + len.max(1) + 4, y), font))?;
            }
        }
        root.present()?;
        Ok(())
    }
}

/// `text` broken at spaces into lines at most `width` pixels wide in `font` (a word wider than
/// that keeps a line of its own).
fn wrap<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    font: &FontDesc<'_>,
    width: u32,
) -> Result<Vec<String>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut lines = vec![String::new()];
    for word in text.split(' ') {
        let last = lines.last_mut().ok_or("no line")?;
        let longer = if last.is_empty() { word.to_owned() } else { format!("{last} {word}") };
        if last.is_empty() || area.estimate_text_size(&longer, &TextStyle::from(font.clone()))?.0 <= width {
            *last = longer;
        } else {
            lines.push(word.to_owned());
        }
    }
    Ok(lines)
}
