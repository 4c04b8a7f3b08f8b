//! Host-side synthesis: WAV or control features in, poses out, through the no_std runtime.

use crate::audio::{read_wav, resample, Audio};
use crate::io::aligned::{aligned, AlignedBytes};
use crate::io::npy::Array;
use anyhow::{bail, Context, Result};
use std::path::Path;
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};

/// The bundled default model (see docs/training.md, "The bundled model": which weights it holds).
pub static DEFAULT_MODEL: &[u8] = include_bytes!("../../models/default.sgw");

/// Reads a model file, or the bundled model when `path` is `None`, into an aligned buffer
/// (so that a version-5 blob's payloads are aligned in memory).
pub fn load_model_bytes(path: Option<&Path>) -> Result<AlignedBytes> {
    let bytes = match path {
        Some(p) => aligned(
            &std::fs::read(p).with_context(|| format!("{}: cannot read model", p.display()))?,
        ),
        None => aligned(DEFAULT_MODEL),
    };
    let name = path.map_or("bundled default model".to_string(), |p| {
        p.display().to_string()
    });
    Model::from_bytes(&bytes).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    Ok(bytes)
}

/// `bytes` (a valid blob of any version this build reads) re-encoded in today's format, the
/// same weights and settings; with the version it had. With `start_pose_from` (another valid
/// blob), its start pose is recorded instead of the blob's own: only where both have the same
/// pose features and pose scalers to the bit (models trained on the same data), since a
/// standardised pose means nothing under other scalers.
pub fn upgraded(bytes: &[u8], start_pose_from: Option<&[u8]>) -> Result<(u16, Vec<u8>)> {
    use stylegestures_weights::Blob;
    let err = |e: stylegestures_weights::Error| anyhow::anyhow!("{e}");
    let mut blob = Blob::from_bytes(bytes).map_err(err)?;
    let donor = start_pose_from
        .map(Blob::from_bytes)
        .transpose()
        .map_err(err)?;
    let old = blob.version;
    blob.version = stylegestures_weights::FORMAT_VERSION;
    if let Some(donor) = &donor {
        let (a, b) = (&blob.scalers, &donor.scalers);
        let same = blob.features.pose_names == donor.features.pose_names
            && a.pose_mean == b.pose_mean
            && a.pose_std == b.pose_std;
        anyhow::ensure!(
            same,
            "the start pose's model has other pose features or pose scalers (not trained on the same data)"
        );
        blob.start_pose = Some(donor.start_pose.ok_or_else(|| {
            anyhow::anyhow!(
                "the start pose's model records none (format 6 blobs of trained models do)"
            )
        })?);
    }
    Ok((old, blob.to_vec().map_err(err)?))
}

/// Parses model bytes that [`load_model_bytes`] already checked.
pub fn model(bytes: &[u8]) -> Result<Model<'_>> {
    Model::from_bytes(bytes).map_err(|e| anyhow::anyhow!("{e}"))
}

/// Poses in feature units (frames x D, row-major), one per 1/fps of audio.
#[derive(Debug, Clone)]
pub struct Poses {
    pub dim: usize,
    pub standardised: Vec<f32>,
    pub features: Vec<f32>,
}

impl Poses {
    pub fn frames(&self) -> usize {
        self.features.len() / self.dim.max(1)
    }

    fn collect(&mut self, p: PoseFrame<'_>) {
        self.standardised.extend_from_slice(p.standardised);
        self.features.extend_from_slice(p.features);
    }
}

/// Runs `f` with a synthesizer on `model` (seeded with `seed`, at `temperature`) in an arena
/// on the heap: the host's stand-in for the static buffer a device would give it.
pub fn with_synthesizer<T>(
    model: &Model<'_>,
    seed: u64,
    temperature: f32,
    f: impl FnOnce(&mut Synthesizer<'_, '_>) -> Result<T>,
) -> Result<T> {
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth =
        Synthesizer::new(model, &mut arena, seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    synth
        .set_temperature(temperature)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    f(&mut synth)
}

/// The gesture style to synthesise with, for a model with a style channel.
#[derive(Debug, Clone, PartialEq)]
pub enum StyleInput {
    /// A value in the feature's own units, for every frame.
    Value(f32),
    /// A quantile (0 to 1) of the training values, for every frame.
    Quantile(f32),
    /// One value per output frame (the feature's units).
    Curve(Vec<f32>),
}

impl StyleInput {
    /// A per-frame curve from a `.npy` of N or N x 1 finite values; errors name the file.
    pub fn curve_from_npy(path: &Path) -> Result<StyleInput> {
        let curve = crate::io::npy::read_npy(path)?;
        if !matches!(curve.shape.as_slice(), [_] | [_, 1]) {
            bail!(
                "{}: a style curve is N or N x 1 values (got shape {:?})",
                path.display(),
                curve.shape
            );
        }
        if !curve.data.iter().all(|v| v.is_finite()) {
            bail!("{}: the style curve holds NaN or infinity", path.display());
        }
        Ok(StyleInput::Curve(curve.data))
    }
}

impl std::str::FromStr for StyleInput {
    type Err = String;

    /// `0.85q` (a quantile) or a plain number (a value).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let parse = |t: &str| t.trim().parse::<f32>().ok().filter(|v| v.is_finite());
        if let Some(q) = s.strip_suffix(['q', 'Q']) {
            match parse(q) {
                Some(q) if (0.0..=1.0).contains(&q) => Ok(StyleInput::Quantile(q)),
                _ => Err(format!("'{s}': a quantile is 0q to 1q, such as 0.85q")),
            }
        } else {
            parse(s).map(StyleInput::Value).ok_or_else(|| {
                format!("'{s}': give a number (the style value) or a quantile such as 0.85q")
            })
        }
    }
}

/// Sets a style value or quantile on `synth` for every frame from now on (a curve is applied
/// frame by frame by whoever feeds the frames: this does nothing for it).
pub fn set_constant_style(synth: &mut Synthesizer<'_, '_>, style: &StyleInput) -> Result<()> {
    match style {
        StyleInput::Value(v) => synth.set_style(*v),
        StyleInput::Quantile(q) => synth.set_style_quantile(*q),
        StyleInput::Curve(_) => Ok(()),
    }
    .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Synthesises from audio: resampled to the model's rate, then PCM through the runtime's
/// front end in 50 ms chunks, and finished so the last second is not lost.
pub fn synth_audio(model: &Model<'_>, audio: &Audio, seed: u64, temperature: f32) -> Result<Poses> {
    synth_audio_progress(model, audio, seed, temperature, None, &mut |_, _| {})
}

/// [`synth_audio`] with a style (`None`: the model's training mean, if it has a style
/// channel), calling `progress(samples done, samples in all)` after each 50 ms chunk.
pub fn synth_audio_progress(
    model: &Model<'_>,
    audio: &Audio,
    seed: u64,
    temperature: f32,
    style: Option<&StyleInput>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Poses> {
    let rate = model.mel_config().sample_rate;
    let samples = if audio.sample_rate == rate {
        std::borrow::Cow::Borrowed(&audio.samples[..])
    } else {
        std::borrow::Cow::Owned(resample(&audio.samples, audio.sample_rate, rate))
    };
    let mut out = Poses {
        dim: model.sizes().pose,
        standardised: Vec::new(),
        features: Vec::new(),
    };
    let chunk = model.mel_config().hop.max(1);
    if let Some(StyleInput::Curve(curve)) = style {
        let frames = model.mel_config().frames_for(samples.len());
        if curve.len() != frames {
            bail!(
                "the style curve has {} values; the speech makes {frames} frames (one per {} ms)",
                curve.len(),
                1000 * chunk / rate as usize
            );
        }
    }
    let runtime = |e: stylegestures_runtime::Error| anyhow::anyhow!("{e}");
    with_synthesizer(model, seed, temperature, |synth| {
        if let Some(s) = style {
            set_constant_style(synth, s)?;
        }
        for (i, c) in samples.chunks(chunk).enumerate() {
            // A chunk of one hop makes at most one frame: give it its value of the curve
            // (the frames made at `finish`, the last ~60 ms, keep the last value set).
            if let Some(StyleInput::Curve(curve)) = style {
                let f = (synth.controls_received() as usize).min(curve.len() - 1);
                synth.set_style(curve[f]).map_err(runtime)?;
            }
            synth
                .push_pcm(c, &mut |p| out.collect(p))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            progress(((i + 1) * chunk).min(samples.len()), samples.len());
        }
        synth
            .finish(&mut |p| out.collect(p))
            .map_err(|e| anyhow::anyhow!("{e}"))
    })?;
    Ok(out)
}

/// Reads a WAV and synthesises from it.
pub fn synth_wav(model: &Model<'_>, wav: &Path, seed: u64, temperature: f32) -> Result<Poses> {
    synth_wav_progress(model, wav, seed, temperature, None, &mut |_, _| {})
}

/// [`synth_wav`] with [`synth_audio_progress`]'s style and callback.
pub fn synth_wav_progress(
    model: &Model<'_>,
    wav: &Path,
    seed: u64,
    temperature: f32,
    style: Option<&StyleInput>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Poses> {
    let audio = read_wav(wav)?;
    synth_audio_progress(model, &audio, seed, temperature, style, progress)
        .with_context(|| format!("{}: synthesis failed", wav.display()))
}

/// The reference's exact sampling loop: standardised control frames (N x C) used as given,
/// no padding, so N - F poses come out; `latents` ((N - F - L) x D) replaces sampling.
pub fn synth_control(
    model: &Model<'_>,
    control: &Array,
    latents: Option<&Array>,
    seed: u64,
    temperature: f32,
) -> Result<Poses> {
    let s = *model.sizes();
    if control.shape.len() != 2 || control.shape[1] != s.control {
        bail!(
            "control must be N x {} (got shape {:?})",
            s.control,
            control.shape
        );
    }
    let n = control.shape[0];
    let generated = n.saturating_sub(s.lookahead + s.seqlen);
    if let Some(z) = latents {
        let ok = match z.shape.as_slice() {
            [rows, d] => *rows == generated && *d == s.pose,
            [rows, d, 1] => *rows == generated && *d == s.pose,
            _ => false,
        };
        if !ok {
            bail!(
                "latents must be {generated} x {} for {n} control frames (got shape {:?})",
                s.pose,
                z.shape
            );
        }
    }
    let mut out = Poses {
        dim: s.pose,
        standardised: Vec::new(),
        features: Vec::new(),
    };
    with_synthesizer(model, seed, temperature, |synth| {
        let mut used = 0usize;
        for i in 0..n {
            let frame = control.row(i);
            let r = match latents {
                Some(z) if synth.next_consumes_latent() => {
                    let latent = &z.data[used * s.pose..(used + 1) * s.pose];
                    used += 1;
                    synth.push_control_with_latent(frame, latent, &mut |p| out.collect(p))
                }
                _ => synth.push_control(frame, &mut |p| out.collect(p)),
            };
            r.map_err(|e| anyhow::anyhow!("control frame {i}: {e}"))?;
        }
        Ok(())
    })?;
    Ok(out)
}
