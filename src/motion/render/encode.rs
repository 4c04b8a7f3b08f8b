//! Pictures to files: an animated GIF (pure Rust, exact palette) or an H.264 MP4 made by the
//! system `ffmpeg`, with the speech muxed in as AAC. Both are written to a temporary file
//! and renamed, so a failure leaves no half-written output.

use super::{RenderOptions, Renderer};
use crate::motion::bvh::Bvh;
use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

/// The container, from the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Gif,
    Mp4,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("gif") => Ok(Format::Gif),
            Some("mp4") => Ok(Format::Mp4),
            _ => bail!(
                "{}: the output must end in .mp4 (H.264 with the speech) or .gif",
                path.display()
            ),
        }
    }
}

/// What [`render_file`] wrote.
pub struct Rendered {
    pub frames: usize,
    pub width: usize,
    pub height: usize,
}

/// Draws every frame of `bvh` into `out` (.gif or .mp4; an MP4 gets `audio` as its sound
/// track). `on_frame` is called after each frame (for a progress bar).
pub fn render_file(
    bvh: &Bvh,
    audio: Option<&Path>,
    out: &Path,
    opts: RenderOptions,
    on_frame: &mut dyn FnMut(usize),
) -> Result<Rendered> {
    let format = Format::of(out)?;
    if bvh.frames() == 0 {
        bail!("the motion has no frames to draw");
    }
    if !(bvh.frame_time > 0.0 && bvh.frame_time.is_finite()) {
        bail!(
            "the motion's frame time {} is not a positive number",
            bvh.frame_time
        );
    }
    if let Some(a) = audio {
        // Read it now, so that a bad file is reported as ours, not as ffmpeg's.
        crate::audio::read_wav(a)?;
        if format == Format::Gif {
            eprintln!(
                "note: a GIF has no sound; {} is not used (write .mp4 for it)",
                a.display()
            );
        }
    }
    let mut renderer = Renderer::new(bvh, opts);
    let done = Rendered {
        frames: renderer.frames(),
        width: renderer.width(),
        height: renderer.height(),
    };
    match format {
        Format::Gif => {
            let bytes = gif_bytes(&mut renderer, bvh.fps(), on_frame)?;
            crate::io::files::write_atomic(out, &bytes)?;
        }
        Format::Mp4 => mp4(&mut renderer, bvh.fps(), audio, out, on_frame)?,
    }
    Ok(done)
}

fn gif_bytes(
    renderer: &mut Renderer,
    fps: f64,
    on_frame: &mut dyn FnMut(usize),
) -> Result<Vec<u8>> {
    let (w, h) = (renderer.width(), renderer.height());
    let (w16, h16) = (
        u16::try_from(w).context("a GIF is at most 65535 pixels wide")?,
        u16::try_from(h).context("a GIF is at most 65535 pixels high")?,
    );
    // GIF delays are whole hundredths of a second.
    let delay = (100.0 / fps).round().max(1.0) as u16;
    if (100.0 / fps - delay as f64).abs() > 1e-6 {
        eprintln!(
            "note: GIF frame delays are whole hundredths of a second; {fps:.3} fps plays at {:.3}",
            100.0 / delay as f64
        );
    }
    let palette: Vec<u8> = renderer
        .draw(0)
        .palette()
        .iter()
        .flatten()
        .copied()
        .collect();
    let mut bytes = Vec::new();
    {
        let mut enc =
            gif::Encoder::new(&mut bytes, w16, h16, &palette).context("cannot start the GIF")?;
        enc.set_repeat(gif::Repeat::Infinite)
            .context("cannot write the GIF")?;
        for f in 0..renderer.frames() {
            let canvas = renderer.draw(f);
            let mut frame = gif::Frame::from_indexed_pixels(w16, h16, canvas.pixels.clone(), None);
            frame.delay = delay;
            enc.write_frame(&frame).context("cannot write the GIF")?;
            on_frame(f + 1);
        }
    }
    Ok(bytes)
}

/// The message when `ffmpeg` cannot be run.
fn no_ffmpeg(out: &Path) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: MP4 output needs the system ffmpeg, which was not found (Debian/Ubuntu: `apt install \
         ffmpeg`); GIF output (-o OUT.gif) works without it",
        out.display()
    )
}

fn mp4(
    renderer: &mut Renderer,
    fps: f64,
    audio: Option<&Path>,
    out: &Path,
    on_frame: &mut dyn FnMut(usize),
) -> Result<()> {
    let tmp = crate::io::files::temporary_path(out);
    let (w, h) = (renderer.width(), renderer.height());
    let mut cmd = Command::new("ffmpeg");
    cmd.args([
        "-nostdin",
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
    ])
    .arg("-video_size")
    .arg(format!("{w}x{h}"))
    .arg("-framerate")
    .arg(format!("{}/1000", (fps * 1000.0).round() as u64))
    .args(["-i", "pipe:0"]);
    if let Some(a) = audio {
        cmd.arg("-i").arg(a).args([
            "-map", "0:v:0", "-map", "1:a:0", "-c:a", "aac", "-b:a", "128k",
        ]);
    }
    cmd.args([
        "-c:v", "libx264", "-preset", "veryfast", "-crf", "20", "-pix_fmt", "yuv420p",
    ])
    .args(["-movflags", "+faststart", "-f", "mp4"])
    .arg(&tmp)
    .stdin(Stdio::piped())
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(no_ffmpeg(out)),
        Err(e) => return Err(e).context("cannot start ffmpeg"),
    };
    let result = (|| -> Result<()> {
        let mut stdin = child.stdin.take().context("ffmpeg's input")?;
        let mut rgb = Vec::new();
        for f in 0..renderer.frames() {
            renderer.draw(f).to_rgb(&mut rgb);
            if stdin.write_all(&rgb).is_err() {
                break; // ffmpeg stopped: its own message follows
            }
            on_frame(f + 1);
        }
        drop(stdin);
        let output = child.wait_with_output().context("waiting for ffmpeg")?;
        if !output.status.success() {
            let why = String::from_utf8_lossy(&output.stderr);
            let why = why
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no message");
            bail!("{}: ffmpeg failed: {why}", out.display());
        }
        std::fs::rename(&tmp, out).with_context(|| format!("{}: cannot write", out.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
