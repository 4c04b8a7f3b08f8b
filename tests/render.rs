//! `render` and `synth --render`: the skeleton is drawn, pixels change exactly where a limb
//! moves, a GIF has one picture per BVH frame at its rate, and an MP4 (checked with ffprobe)
//! has as many video frames as the BVH, the speech as an AAC stream of the audio's duration
//! (within one frame); without ffmpeg, MP4 is a clear error and GIF still works.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::render::{RenderOptions, Renderer};

fn speech_wav() -> PathBuf {
    root().join("examples/speech.wav")
}

/// Decoded GIF: (width, height, per frame (delay, palette indices)).
fn read_gif(path: &Path) -> (usize, usize, Vec<(u16, Vec<u8>)>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (dec.width() as usize, dec.height() as usize);
    let mut frames = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.width as usize, f.height as usize), (w, h), "full frames");
        frames.push((f.delay, f.buffer.to_vec()));
    }
    (w, h, frames)
}

/// The bundled skeleton's rest pose for `frames` frames, with RightArm's first rotation
/// channel swept from 0 to 60 degrees.
fn swinging_right_arm(frames: usize) -> Bvh {
    let mut bvh = Bvh::from_file(root().join("assets/genea_upper_body.bvh")).unwrap();
    let rest = bvh.frame(0).to_vec();
    let arm = bvh.joint_index("RightArm").expect("RightArm");
    let ch = bvh.joints[arm].channel_start
        + bvh.joints[arm]
            .channels
            .iter()
            .position(|c| !c.is_position())
            .unwrap();
    bvh.motion.clear();
    for f in 0..frames {
        let mut row = rest.clone();
        row[ch] += 60.0 * f as f64 / (frames - 1) as f64;
        bvh.motion.extend_from_slice(&row);
    }
    bvh.frame_time = 0.05;
    bvh
}

fn distance_to_segment(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

#[test]
fn pixels_change_exactly_where_the_arm_moves() {
    let bvh = swinging_right_arm(9);
    let mut r = Renderer::new(&bvh, RenderOptions::default());
    let first = r.draw(0).pixels.clone();
    let last = r.draw(8).pixels.clone();
    let w = r.width();
    let drawn = first.iter().filter(|&&i| i != 0).count();
    assert!(drawn > 2000, "the skeleton is drawn: {drawn} pixels");
    // The bones that moved, where they were and where they are: every changed pixel is
    // within a line's reach of one of them.
    let (before, after) = (r.bone_pixels(0, 0), r.bone_pixels(0, 8));
    let moved: Vec<[[f32; 2]; 2]> = before
        .iter()
        .zip(&after)
        .filter(|(a, b)| a != b)
        .flat_map(|(a, b)| [*a, *b])
        .collect();
    assert!(
        !moved.is_empty() && moved.len() < before.len(),
        "only some bones moved"
    );
    let (bone, disc) = r.ink_radius();
    let reach = bone.max(disc) + 1.0;
    let mut changed = 0;
    for (i, (a, b)) in first.iter().zip(&last).enumerate() {
        if a == b {
            continue;
        }
        changed += 1;
        let p = [(i % w) as f32 + 0.5, (i / w) as f32 + 0.5];
        assert!(
            moved
                .iter()
                .any(|[a, b]| distance_to_segment(p, *a, *b) <= reach),
            "pixel {p:?} changed away from the moving arm"
        );
    }
    assert!(
        changed > 200,
        "the arm's move changes the picture: {changed} pixels"
    );
}

#[test]
fn gif_has_a_picture_per_frame_at_the_bvh_rate() {
    let dir = tempfile::tempdir().unwrap();
    let bvh_path = dir.path().join("arm.bvh");
    std::fs::write(&bvh_path, swinging_right_arm(12).to_bvh_string()).unwrap();
    let gif_path = dir.path().join("arm.gif");
    run_ok(
        exe()
            .arg("render")
            .arg(&bvh_path)
            .arg("-o")
            .arg(&gif_path)
            .arg("--side"),
    );
    let (w, h, frames) = read_gif(&gif_path);
    assert_eq!(frames.len(), 12, "one picture per BVH frame");
    assert!(
        frames.iter().all(|(d, _)| *d == 5),
        "20 fps = 5/100 s per frame"
    );
    assert_eq!(
        (w, h),
        (720, 480),
        "front and side views, 3:4 each, 480 high"
    );
    // Both views are drawn: ink in the left and the right half.
    let ink_in = |x0: usize, x1: usize| {
        frames[0]
            .1
            .iter()
            .enumerate()
            .filter(|(i, &p)| p != 0 && (x0..x1).contains(&(i % w)))
            .count()
    };
    assert!(ink_in(0, w / 2) > 1000 && ink_in(w / 2, w) > 1000);
    assert_ne!(frames[0].1, frames[11].1, "the arm moved");
}

fn ffprobe(path: &Path, stream: &str, entries: &str) -> String {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", stream])
        .args(["-show_entries", &format!("stream={entries}")])
        .args(["-of", "default=noprint_wrappers=1:nokey=1"])
        .arg(path)
        .output()
        .expect("ffprobe (Debian package ffmpeg; scripts/test installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn synth_render_writes_an_mp4_with_the_speech() {
    let dir = tempfile::tempdir().unwrap();
    let (bvh_path, mp4) = (dir.path().join("g.bvh"), dir.path().join("g.mp4"));
    run_ok(
        exe()
            .arg("synth")
            .arg(speech_wav())
            .arg("-o")
            .arg(&bvh_path)
            .arg("--render")
            .arg(&mp4),
    );
    let frames = Bvh::from_file(&bvh_path).unwrap().frames();
    let video = ffprobe(&mp4, "v:0", "codec_name,nb_read_frames");
    assert_eq!(
        video,
        format!("h264\n{frames}"),
        "H.264, one frame per BVH frame"
    );
    let audio = ffprobe(&mp4, "a:0", "codec_name,duration");
    let mut lines = audio.lines();
    assert_eq!(lines.next(), Some("aac"), "the speech as AAC");
    let duration: f64 = lines.next().unwrap().parse().unwrap();
    let wav = stylegestures::audio::read_wav(&speech_wav()).unwrap();
    let want = wav.samples.len() as f64 / wav.sample_rate as f64;
    assert!(
        (duration - want).abs() <= 0.05,
        "audio {duration} s vs the WAV's {want} s (one frame is 0.05 s)"
    );
}

#[test]
fn without_ffmpeg_mp4_is_a_clear_error_and_gif_still_works() {
    let dir = tempfile::tempdir().unwrap();
    let bvh_path = dir.path().join("arm.bvh");
    std::fs::write(&bvh_path, swinging_right_arm(4).to_bvh_string()).unwrap();
    let empty_path = dir.path().join("no-programs");
    std::fs::create_dir(&empty_path).unwrap();
    let mp4 = dir.path().join("arm.mp4");
    let res = exe()
        .env("PATH", &empty_path)
        .arg("render")
        .arg(&bvh_path)
        .arg("-o")
        .arg(&mp4)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(1), "{err}");
    assert!(
        err.contains("apt install ffmpeg") && err.contains("arm.mp4"),
        "{err}"
    );
    assert!(!mp4.exists());
    let gif_path = dir.path().join("arm.gif");
    run_ok(
        exe()
            .env("PATH", &empty_path)
            .arg("render")
            .arg(&bvh_path)
            .arg("-o")
            .arg(&gif_path),
    );
    assert_eq!(read_gif(&gif_path).2.len(), 4);
    // Neither container: a clear error.
    let res = exe()
        .arg("render")
        .arg(&bvh_path)
        .arg("-o")
        .arg(dir.path().join("arm.avi"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&res.stderr).contains(".mp4"));
}
