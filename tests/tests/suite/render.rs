//! `gnrel demo --clip/--gif`: a rendered clip of a shipped policy losing a joint, its frames
//! decoded back and looked at; a machine without OpenGL or ffmpeg refused before any work.
use gnrel_tests::{gnrel, repo_path};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-render-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d.join(name)
}

fn utf8(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// The clip's frames, decoded by the same ffmpeg: RGB, `w × h` each.
fn decode(ffmpeg: &Path, clip: &Path, (w, h): (usize, usize)) -> Vec<Vec<u8>> {
    let out = std::process::Command::new(ffmpeg)
        .args(["-loglevel", "error", "-nostdin", "-i", utf8(clip), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .expect("run ffmpeg");
    assert!(out.status.success(), "ffmpeg could not decode {}: {}", clip.display(), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.stdout.len() % (w * h * 3), 0, "{} bytes are not whole {w}×{h} frames", out.stdout.len());
    out.stdout.chunks(w * h * 3).map(<[u8]>::to_vec).collect()
}

#[test]
fn a_clip_shows_the_robot_and_the_alarm_naming_its_joint() {
    let ffmpeg = gnrel_render::default_ffmpeg();
    let (mp4, gif, png) = (tmp("cheetah.mp4"), tmp("cheetah.gif"), tmp("heat.png"));
    let policy = repo_path("policies/half_cheetah.gnrl");
    let (from, steps) = (30, 42);
    let out = gnrel()
        .args(["demo", "--policy", utf8(&policy), "--steps", &steps.to_string(), "--fault", "actuator:bthigh:blocked@32"])
        .args(["--clip", utf8(&mp4), "--gif", utf8(&gif), "--clip-size", "384x288", "--clip-from", &from.to_string()])
        .args(["--gif-width", "96", "--heatmap", utf8(&png), "--force"])
        .output()
        .expect("run gnrel");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    // HalfCheetah runs at 20 Hz: every step is a frame.
    let frames = steps - from;
    assert!(stdout.contains(&format!("clip: {frames} frames, 384×288 at 20.0 fps")), "{stdout}");
    assert!(stdout.contains("ALARM") && stdout.contains("actuator:bthigh"), "the demo's story names the joint: {stdout}");
    let bytes = std::fs::read(&mp4).expect("the MP4");
    assert_eq!(&bytes[4..8], b"ftyp", "an MP4 container");
    assert_eq!(&std::fs::read(&gif).expect("the GIF")[..6], b"GIF89a");
    let decoded = decode(&ffmpeg, &mp4, (384, 288));
    assert_eq!(decoded.len(), frames);
    // Every frame has the robot and the scene in it, not a blank: contrast across the frame.
    for (i, f) in decoded.iter().enumerate() {
        let mean = f.iter().map(|&v| f64::from(v)).sum::<f64>() / f.len() as f64;
        let spread = (f.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
        assert!(spread > 20.0, "frame {i} is flat: mean {mean:.0}, spread {spread:.1}");
    }
    // The robot moves and its colours follow its relevance: consecutive frames differ.
    assert!(decoded.windows(2).all(|w| w[0] != w[1]), "a frame repeats the one before");
    // From the alarm on, the story is written on the frame in red: the left of the band's rows
    // under the title (where the robot, in the middle, is not) has red text in the last frame
    // and none in the first (before the fault).
    let red = |f: &[u8]| {
        (18..63).flat_map(|y| (0..100).map(move |x| 3 * (y * 384 + x))).filter(|&i| f[i] > 170 && f[i + 1] < 140 && f[i + 2] < 140).count()
    };
    let (first, last) = (red(&decoded[0]), red(&decoded[frames - 1]));
    assert!(first < 5 && last > 40, "the alarm's red text: {first} red pixels in the first frame's band, {last} in the last's");
    let gif_frames = decode(&ffmpeg, &gif, (96, 72));
    assert!(!gif_frames.is_empty() && gif_frames.len() <= frames, "{} GIF frames", gif_frames.len());
}

#[test]
fn a_clip_without_opengl_or_ffmpeg_is_refused_before_the_run() {
    let mp4 = tmp("refused.mp4");
    let png = tmp("refused.png");
    // libglvnd finds no EGL vendor: MuJoCo's renderer cannot get a context.
    let out = gnrel()
        .args(["demo", "--steps", "5", "--clip", utf8(&mp4), "--heatmap", utf8(&png), "--force"])
        .env("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent/egl_vendor.json")
        .output()
        .expect("run gnrel");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("no OpenGL back-end") && stderr.contains("libegl-mesa0"), "{stderr}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("episode:"), "refused before the run");
    assert!(!mp4.exists() && !png.exists(), "nothing written");
    let out = gnrel()
        .args(["demo", "--steps", "5", "--clip", utf8(&mp4), "--heatmap", utf8(&png), "--force", "--ffmpeg", "/nonexistent/ffmpeg"])
        .output()
        .expect("run gnrel");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("ffmpeg (/nonexistent/ffmpeg)"), "{stderr}");
    assert!(!mp4.exists() && !png.exists(), "nothing written");
    // Names and sizes are checked as flags.
    for bad in [
        &["--clip", "clip.avi"][..],
        &["--gif", "clip.png"],
        &["--clip-size", "480x361"],
        &["--gif", utf8(&mp4.with_extension("gif")), "--clip-from", "5"],
    ] {
        let out = gnrel().args(["demo", "--steps", "5", "--heatmap", utf8(&png), "--force"]).args(bad).output().expect("run gnrel");
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
    }
    assert!(!png.exists(), "nothing written");
}
