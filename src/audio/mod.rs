//! WAV input, band-limited resampling and the host-side log-mel features (built on the
//! runtime's streaming front end, so host and device compute the same numbers).

pub mod features;
pub mod loudness;

use anyhow::{anyhow, bail, Context, Result};
use std::path::Path;
use stylegestures_runtime::frontend::{MelConfig, MelFrontend, MAX_SAMPLE};

/// Mono audio, samples nominally in [-1, 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    pub sample_rate: u32,
    pub samples: Vec<f32>,
}

/// Lowest sample rate a WAV may declare (below, there is no speech to hear, and resampling
/// to the model's rate would multiply the length absurdly).
pub const MIN_SAMPLE_RATE: u32 = 1000;
/// Highest sample rate a WAV may declare.
pub const MAX_SAMPLE_RATE: u32 = 768_000;

/// Reads a PCM WAV file (8/16/24/32-bit integer or 32-bit float), averaging channels to
/// mono. Integers are scaled by `2^(bits-1)` (8-bit unsigned around 128), so 16-bit data
/// becomes `x / 32768`. Errors are one line naming the file.
pub fn read_wav(path: &Path) -> Result<Audio> {
    read_wav_inner(path).map_err(|e| anyhow!("{}: {e}", path.display()))
}

fn read_wav_inner(path: &Path) -> Result<Audio> {
    let bytes = std::fs::read(path).map_err(|e| anyhow!("cannot open: {e}"))?;
    parse_wav(&bytes)
}

/// [`read_wav`] on a WAV file's bytes held in memory (errors do not name a file).
pub fn parse_wav(bytes: &[u8]) -> Result<Audio> {
    let reader = hound::WavReader::new(std::io::Cursor::new(bytes)).map_err(describe_open_error)?;
    let spec = reader.spec();
    if spec.channels == 0 {
        bail!("WAV header declares zero channels");
    }
    if !(MIN_SAMPLE_RATE..=MAX_SAMPLE_RATE).contains(&spec.sample_rate) {
        bail!(
            "WAV header declares a sample rate of {} Hz; speech needs {MIN_SAMPLE_RATE} to {MAX_SAMPLE_RATE} Hz",
            spec.sample_rate
        );
    }
    let scale = sample_scale(spec)?;
    // Bound the allocation by the data size: the header's count may be a lie.
    let width = (spec.bits_per_sample as u64).div_ceil(8).max(1);
    let promised = reader.len();
    let cap = (promised as u64).min(bytes.len() as u64 / width) as usize;
    let interleaved = match spec.sample_format {
        hound::SampleFormat::Float => collect(reader.into_samples::<f32>(), promised, cap, |x| x)?,
        hound::SampleFormat::Int => collect(reader.into_samples::<i32>(), promised, cap, |x| {
            x as f32 * scale
        })?,
    };
    if interleaved.is_empty() {
        bail!("contains no audio samples");
    }
    if let Some(i) = interleaved.iter().position(|x| !x.is_finite()) {
        bail!("sample {i} is not a finite number (NaN or infinity)");
    }
    if let Some(i) = interleaved.iter().position(|x| x.abs() > MAX_SAMPLE) {
        bail!(
            "sample {i} is {:e}: float samples must be within +-1e6 (nominally +-1)",
            interleaved[i]
        );
    }
    Ok(Audio {
        sample_rate: spec.sample_rate,
        samples: downmix(&interleaved, spec.channels as usize),
    })
}

fn describe_open_error(e: hound::Error) -> anyhow::Error {
    match e {
        hound::Error::IoError(io) if is_short_read(&io) => {
            anyhow!("not a WAV file (or its header is truncated)")
        }
        hound::Error::IoError(io) => anyhow!("cannot read: {io}"),
        hound::Error::FormatError(why) => anyhow!("not a valid WAV file: {why}"),
        hound::Error::Unsupported => anyhow!("unsupported WAV format (need PCM integer or float)"),
        other => anyhow!("cannot read WAV header: {other}"),
    }
}

/// The file ended early (hound reports this as `Other`, "Failed to read enough bytes.").
fn is_short_read(e: &std::io::Error) -> bool {
    e.kind() == std::io::ErrorKind::UnexpectedEof || e.to_string().contains("read enough bytes")
}

/// Integer scale `1 / 2^(bits-1)`; errors for formats `read_wav` does not handle.
fn sample_scale(spec: hound::WavSpec) -> Result<f32> {
    match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Float, 32) => Ok(1.0),
        (hound::SampleFormat::Int, bits @ (8 | 16 | 24 | 32)) => {
            Ok(1.0 / (1u64 << (bits - 1)) as f32)
        }
        (format, bits) => bail!("unsupported WAV format: {bits}-bit {format:?} samples"),
    }
}

/// Reads every sample; a read error (data shorter than the header says) is an error,
/// never a silently shortened signal.
fn collect<S>(
    samples: impl Iterator<Item = hound::Result<S>>,
    promised: u32,
    cap: usize,
    to_f32: impl Fn(S) -> f32,
) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(cap);
    for (i, s) in samples.enumerate() {
        match s {
            Ok(s) => out.push(to_f32(s)),
            Err(hound::Error::IoError(e)) if is_short_read(&e) => {
                bail!("truncated: audio data ends after {i} of the {promised} samples the header declares")
            }
            Err(hound::Error::IoError(e)) => bail!("read error after {i} samples: {e}"),
            Err(e) => bail!("unsupported WAV format: {e}"),
        }
    }
    Ok(out)
}

/// Averages interleaved channels (hound guarantees whole frames).
fn downmix(interleaved: &[f32], channels: usize) -> Vec<f32> {
    if channels == 1 {
        return interleaved.to_vec();
    }
    interleaved
        .chunks_exact(channels)
        .map(|frame| (frame.iter().map(|&x| x as f64).sum::<f64>() / channels as f64) as f32)
        .collect()
}

/// Writes mono 16-bit PCM (`round(x * 32768)`, clamped).
pub fn write_wav_i16(path: &Path, audio: &Audio) -> Result<()> {
    let bytes = encode_wav_i16(audio)?;
    crate::io::files::write_atomic(path, &bytes)
        .with_context(|| format!("{}: cannot write WAV", path.display()))
}

/// The bytes of [`write_wav_i16`]'s file.
pub fn encode_wav_i16(audio: &Audio) -> Result<Vec<u8>> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: audio.sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut bytes = std::io::Cursor::new(Vec::with_capacity(44 + 2 * audio.samples.len()));
    let mut w = hound::WavWriter::new(&mut bytes, spec).context("cannot encode WAV")?;
    for &x in &audio.samples {
        w.write_sample((x * 32768.0).round().clamp(-32768.0, 32767.0) as i16)
            .context("cannot encode WAV")?;
    }
    w.finalize().context("cannot encode WAV")?;
    Ok(bytes.into_inner())
}

// ---------------------------------------------------------------------------------------
// Resampling.

/// Zero crossings of the sinc on each side of the kernel centre.
const ZERO_CROSSINGS: f64 = 32.0;
/// Kaiser window shape (about 90 dB stop-band attenuation).
const KAISER_BETA: f64 = 9.0;
/// Cut-off as a fraction of the lower Nyquist frequency.
const ROLLOFF: f64 = 0.95;
/// Most kernel phases tabulated; beyond that the phase is rounded to the nearest one.
const MAX_PHASES: usize = 4096;
/// Most taps tabulated in all (phases are cut to fit).
const MAX_TAPS: usize = 1 << 22;

/// Band-limited resampling with a Kaiser-windowed sinc (cut-off at 0.95 of the lower
/// Nyquist frequency, 32 zero crossings per side). Output length is
/// `round(n * to / from)`; the signal is taken as zero outside its ends. Returns the
/// input unchanged when `from == to`, and nothing when either rate is 0.
pub fn resample(samples: &[f32], from: u32, to: u32) -> Vec<f32> {
    if from == to {
        return samples.to_vec();
    }
    if from == 0 || to == 0 || samples.is_empty() {
        return Vec::new();
    }
    let out_len = ((samples.len() as u128 * to as u128 + from as u128 / 2) / from as u128) as usize;
    let g = gcd(from as u64, to as u64);
    let (step, phases) = (from as u64 / g, to as u64 / g);
    // Output j sits at input position j * step / phases.
    let kernel = Kernel::new(from, to, phases);
    let mut out = Vec::with_capacity(out_len);
    for j in 0..out_len as u64 {
        let pos = j as u128 * step as u128;
        let base = (pos / phases as u128) as i64;
        let frac = (pos % phases as u128) as u64;
        let phase =
            ((frac as u128 * kernel.phases as u128 + phases as u128 / 2) / phases as u128) as usize;
        // A phase that rounds up to a whole sample is phase 0 of the next one.
        let (base, phase) = if phase == kernel.phases {
            (base + 1, 0)
        } else {
            (base, phase)
        };
        out.push(kernel.apply(samples, base, phase));
    }
    out
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Polyphase table: for each phase `p` (output at input position `base + p / phases`),
/// the taps for input samples `base - half + 1 ..= base + half`, normalised to unit sum.
struct Kernel {
    phases: usize,
    half: usize,
    taps: Vec<f32>,
}

impl Kernel {
    fn new(from: u32, to: u32, exact_phases: u64) -> Self {
        // Cut-off in cycles per input sample.
        let fc = ROLLOFF * 0.5 * from.min(to) as f64 / from as f64;
        let reach = ZERO_CROSSINGS / (2.0 * fc);
        let half = reach.ceil() as usize + 1;
        let width = 2 * half;
        let limit = (MAX_TAPS / width).clamp(1, MAX_PHASES);
        let phases = usize::try_from(exact_phases).map_or(limit, |p| p.min(limit));
        let mut taps = vec![0f32; phases * width];
        for (p, row) in taps.chunks_exact_mut(width).enumerate() {
            let frac = p as f64 / phases as f64;
            let mut sum = 0.0;
            let mut tmp = vec![0f64; width];
            for (i, t) in tmp.iter_mut().enumerate() {
                // Distance from input sample base - half + 1 + i to the output position.
                let x = (i as f64 - (half as f64 - 1.0)) - frac;
                *t = windowed_sinc(x, fc, reach);
                sum += *t;
            }
            for (r, t) in row.iter_mut().zip(&tmp) {
                *r = (t / sum) as f32;
            }
        }
        Kernel { phases, half, taps }
    }

    fn apply(&self, x: &[f32], base: i64, phase: usize) -> f32 {
        let width = 2 * self.half;
        let row = &self.taps[phase * width..(phase + 1) * width];
        let first = base - self.half as i64 + 1;
        // Clip the tap range to the signal (zeros outside).
        let lo = (-first).clamp(0, width as i64) as usize;
        let hi = (x.len() as i64 - first).clamp(lo as i64, width as i64) as usize;
        if lo == hi {
            return 0.0;
        }
        let xs = &x[(first + lo as i64) as usize..(first + hi as i64) as usize];
        row[lo..hi]
            .iter()
            .zip(xs)
            .map(|(&w, &s)| w as f64 * s as f64)
            .sum::<f64>() as f32
    }
}

/// `2 fc sinc(2 fc x)` under a Kaiser window reaching zero at `|x| = reach`.
fn windowed_sinc(x: f64, fc: f64, reach: f64) -> f64 {
    if x.abs() >= reach {
        return 0.0;
    }
    let arg = 2.0 * fc * x;
    let sinc = if arg == 0.0 {
        1.0
    } else {
        (std::f64::consts::PI * arg).sin() / (std::f64::consts::PI * arg)
    };
    let r = x / reach;
    let window = bessel_i0(KAISER_BETA * (1.0 - r * r).sqrt()) / bessel_i0(KAISER_BETA);
    2.0 * fc * sinc * window
}

/// Modified Bessel function of the first kind, order 0 (power series).
fn bessel_i0(x: f64) -> f64 {
    let q = x * x / 4.0;
    let (mut term, mut sum) = (1.0, 1.0);
    for k in 1..64 {
        term *= q / (k * k) as f64;
        sum += term;
        if term < sum * 1e-17 {
            break;
        }
    }
    sum
}

// ---------------------------------------------------------------------------------------
// Features.

/// Log-mel features of `audio` as a flat row-major `frames x n_mels` matrix
/// (`frames = 1 + n / hop`), resampled to `cfg.sample_rate` first when the rates differ.
pub fn log_mel(audio: &Audio, cfg: &MelConfig) -> Result<Vec<f32>> {
    let resampled;
    let samples = if audio.sample_rate == cfg.sample_rate {
        &audio.samples
    } else {
        resampled = resample(&audio.samples, audio.sample_rate, cfg.sample_rate);
        &resampled
    };
    let mut arena = vec![0f32; MelFrontend::arena_len(cfg).context("mel configuration")?];
    let mut fe = MelFrontend::new(*cfg, &mut arena)?;
    let len = cfg.frames_for(samples.len()).saturating_mul(cfg.n_mels);
    let mut mel = Vec::with_capacity(len);
    let mut sink = |m: &[f32]| mel.extend_from_slice(m);
    fe.push(samples, &mut sink).context("audio samples")?;
    fe.finish(&mut sink)?;
    Ok(mel)
}
