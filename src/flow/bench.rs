//! Per-frame synthesis latency of a model, one thread, batch 1, after warm-up; and random
//! models of the project's three reference sizes, so no checkpoint is needed to measure.

use crate::flow::export::{build_blob, BlobMeta, Quant};
use crate::flow::params::{FlowParams, RnnParams, StepParams};
use anyhow::{anyhow, Result};
use serde_json::json;
use std::time::Instant;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_runtime::{Kernels, Model};
use stylegestures_weights::{CellType, PadMode, Prior};

/// The reference shapes: 45 pose and 27 control features, 5 past poses, 20 future control
/// frames, two LSTM layers per coupling network (the GENEA 2020 entry's layout).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// K 4, H 64 (the small_lstm fixture's size).
    Small,
    /// K 8, H 128.
    Medium,
    /// K 16, H 512: the GENEA 2020 entry (82 M parameters).
    Genea,
}

impl Preset {
    /// (flow steps, hidden units)
    pub fn size(self) -> (usize, usize) {
        match self {
            Preset::Small => (4, 64),
            Preset::Medium => (8, 128),
            Preset::Genea => (16, 512),
        }
    }
}

/// A flow of the preset's shape with random weights (PyTorch's LSTM initialisation,
/// uniform in +-1/sqrt(H); small random 1x1 maps and coupling outputs).
pub fn random_flow(preset: Preset, seed: u64) -> FlowParams {
    random_flow_with_control(preset, 27, seed)
}

/// [`random_flow`] with `control_dim` control features (28: the mel bands and a style).
pub fn random_flow_with_control(preset: Preset, control_dim: usize, seed: u64) -> FlowParams {
    let (k, hidden) = preset.size();
    let (pose_dim, seqlen, lookahead) = (45, 5, 20);
    let mut rng = Pcg32::new(seed);
    let mut uniform = |n: usize, bound: f32| -> Vec<f32> {
        (0..n)
            .map(|_| (rng.uniform() * 2.0 - 1.0) * bound)
            .collect()
    };
    let z1 = pose_dim / 2;
    let z2 = pose_dim - z1;
    let cond = seqlen * pose_dim + (seqlen + 1 + lookahead) * control_dim;
    let bound = 1.0 / (hidden as f32).sqrt();
    let gates = 4 * hidden;
    let steps = (0..k)
        .map(|step| {
            let layer = |input: usize, u: &mut dyn FnMut(usize, f32) -> Vec<f32>| RnnParams {
                w_ih: u(gates * input, bound),
                w_hh: u(gates * hidden, bound),
                b_ih: u(gates, bound),
                b_hh: u(gates, bound),
            };
            let layers = vec![layer(z1 + cond, &mut uniform), layer(hidden, &mut uniform)];
            // A fixed, step-dependent permutation (reversal rotated by the step).
            let perm = (0..pose_dim)
                .map(|i| (pose_dim - 1 - i + step) % pose_dim)
                .collect();
            StepParams {
                actnorm_bias: uniform(pose_dim, 0.1),
                actnorm_logs: uniform(pose_dim, 0.1),
                perm,
                sign_s: (0..pose_dim)
                    .map(|i| if i % 3 == 0 { -1.0 } else { 1.0 })
                    .collect(),
                log_s: uniform(pose_dim, 0.1),
                l: uniform(pose_dim * pose_dim, 0.05),
                u: uniform(pose_dim * pose_dim, 0.05),
                layers,
                out_w: uniform(2 * z2 * hidden, 0.01),
                out_b: uniform(2 * z2, 0.01),
            }
        })
        .collect();
    FlowParams {
        pose_dim,
        control_dim,
        seqlen,
        lookahead,
        hidden,
        cell: CellType::Lstm,
        prior: Prior::Normal,
        coupling: stylegestures_weights::CouplingScale::Sigmoid,
        steps,
    }
}

/// The blob of [`random_flow`] at `quant` (16 kHz audio, identity scalers).
pub fn random_blob(preset: Preset, quant: Quant) -> Result<Vec<u8>> {
    let flow = random_flow(preset, 7);
    let mut meta = BlobMeta::stylegestures_default(16000, PadMode::Constant, 45, 27);
    let (k, h) = preset.size();
    meta.notes = format!("random weights, bench preset {preset:?} (K {k}, H {h})");
    build_blob(&flow, &meta, quant)
}

/// What a benchmark feeds the synthesizer per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchInput {
    /// One hop of PCM through the log-mel front end, then the flow (what `synth` does).
    Pcm,
    /// One standardised control frame straight into the flow.
    Control,
    /// One hop of PCM through the log-mel front end alone (no flow): the front end's share
    /// of a `pcm` frame.
    FrontEnd,
}

impl BenchInput {
    /// The name `--input` takes.
    pub fn name(self) -> &'static str {
        match self {
            BenchInput::Pcm => "pcm",
            BenchInput::Control => "control",
            BenchInput::FrontEnd => "front-end",
        }
    }
}

/// Timing figures of one benchmark run.
#[derive(Debug, Clone)]
pub struct BenchResult {
    pub kernels: &'static str,
    pub input: BenchInput,
    pub frames: usize,
    pub per_frame_ms_median: f64,
    pub per_frame_ms_p10: f64,
    pub per_frame_ms_p90: f64,
    /// Compute time per frame over the frame's duration (1/fps): below 1 is faster than real time.
    pub real_time_factor: f64,
    pub arena_bytes: usize,
    pub weights_bytes: usize,
}

impl BenchResult {
    pub fn to_json(&self, model: &Model<'_>) -> serde_json::Value {
        let d = &model.blob().dims;
        json!({
            "kernels": self.kernels,
            "input": self.input.name(),
            "frames": self.frames,
            "per_frame_ms_median": self.per_frame_ms_median,
            "per_frame_ms_p10": self.per_frame_ms_p10,
            "per_frame_ms_p90": self.per_frame_ms_p90,
            "real_time_factor": self.real_time_factor,
            "algorithmic_latency_ms": crate::flow::stream::latency_ms(model),
            "arena_bytes": self.arena_bytes,
            "weights_bytes": self.weights_bytes,
            "weights": crate::flow::inspect::describe(model)["weights"],
            "flow_steps": d.flow_steps,
            "hidden": d.hidden,
            "threads": 1,
            "batch": 1,
        })
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// How many frames a benchmark times: at least `frames`, and on until the timed frames have
/// taken `seconds` of wall time (so that a host whose speed changes within seconds is sampled
/// over a span, not at one moment), after `warmup` untimed ones.
#[derive(Debug, Clone, Copy)]
pub struct Sampling {
    pub frames: usize,
    pub seconds: f64,
    pub warmup: usize,
}

impl Sampling {
    /// Whether the frames timed so far are enough.
    fn done(&self, timed: &Timed) -> bool {
        timed.times.len() >= self.frames && timed.total_ms >= 1e3 * self.seconds
    }
}

/// Milliseconds per timed frame, with their running total (summing the list before each
/// frame would take longer than the frames, and stream it through the caches they use).
#[derive(Debug, Default)]
struct Timed {
    times: Vec<f64>,
    total_ms: f64,
}

impl Timed {
    fn push(&mut self, ms: f64) {
        self.times.push(ms);
        self.total_ms += ms;
    }
}

/// Times generated frames as `sampling` says, each from random input: one hop of noise PCM,
/// or one random standardised control frame; or hops of the front end alone.
pub fn bench(model: &Model<'_>, input: BenchInput, sampling: Sampling) -> Result<BenchResult> {
    let Sampling { warmup, .. } = sampling;
    let s = *model.sizes();
    let from_pcm = match input {
        BenchInput::Pcm => true,
        BenchInput::Control => false,
        BenchInput::FrontEnd => {
            let times = front_end_times(model, sampling)?;
            return Ok(result(model, input, times));
        }
    };
    let mut rng = Pcg32::new(99);
    let mut spare = None;
    let mut control = vec![0f32; s.control];
    let mut pcm = vec![0f32; model.mel_config().hop];
    let generated = std::cell::Cell::new(0usize);
    let mut sink = |p: stylegestures_runtime::PoseFrame<'_>| {
        if p.generated {
            generated.set(generated.get() + 1)
        }
    };
    // Only pushes that generate a frame through the flow are timed, after `warmup` of them
    // (before, the windows fill and, from PCM, the front end's centred STFT).
    let mut timed = Timed::default();
    crate::flow::synthesis::with_synthesizer(model, 1, model.default_temperature(), |synth| {
        let mut pushes = 0usize;
        while !sampling.done(&timed) {
            let before = generated.get();
            // The input is made before the clock starts.
            if from_pcm {
                noise_pcm(&mut pcm, &mut rng, &mut spare);
            } else {
                control.iter_mut().for_each(|c| *c = rng.normal(&mut spare));
            }
            let t0 = Instant::now();
            if from_pcm {
                synth.push_pcm(&pcm, &mut sink)
            } else {
                synth.push_control(&control, &mut sink)
            }
            .map_err(|e| anyhow!("{e}"))?;
            let dt = t0.elapsed().as_secs_f64() * 1e3;
            pushes += 1;
            if generated.get() > before && generated.get() > warmup {
                timed.push(dt);
            }
            if pushes > 10 * (s.seqlen + s.lookahead + warmup + generated.get()) + 1000 {
                anyhow::bail!("the synthesizer stopped producing frames");
            }
        }
        Ok(())
    })?;
    Ok(result(model, input, timed.times))
}

/// Milliseconds per hop of noise PCM through the model's log-mel front end alone, each hop
/// completing one mel frame (after `warmup` hops, and after the first frames, which wait for
/// the centred window's second half).
fn front_end_times(model: &Model<'_>, sampling: Sampling) -> Result<Vec<f64>> {
    let Sampling { warmup, .. } = sampling;
    use stylegestures_runtime::frontend::MelFrontend;
    let cfg = *model.mel_config();
    let mut arena = vec![0f32; MelFrontend::arena_len(&cfg).map_err(|e| anyhow!("{e}"))?];
    let mut front = MelFrontend::new(cfg, &mut arena).map_err(|e| anyhow!("{e}"))?;
    let mut rng = Pcg32::new(99);
    let mut spare = None;
    let mut pcm = vec![0f32; cfg.hop];
    let mut emitted = 0usize;
    let mut timed = Timed::default();
    let mut pushes = 0usize;
    while !sampling.done(&timed) {
        noise_pcm(&mut pcm, &mut rng, &mut spare);
        let before = emitted;
        let t0 = Instant::now();
        front
            .push(&pcm, &mut |_| emitted += 1)
            .map_err(|e| anyhow!("{e}"))?;
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        pushes += 1;
        if emitted > before && pushes > warmup + cfg.n_fft / cfg.hop.max(1) + 1 {
            timed.push(dt);
        }
        if pushes > 10 * (timed.times.len() + warmup) + 1000 {
            anyhow::bail!("the front end stopped producing frames");
        }
    }
    Ok(timed.times)
}

/// Fills one hop of the benchmarks' PCM: Gaussian noise at 0.1 of full scale.
fn noise_pcm(pcm: &mut [f32], rng: &mut Pcg32, spare: &mut Option<f32>) {
    pcm.iter_mut().for_each(|v| *v = 0.1 * rng.normal(spare));
}

/// The figures of `times` (ms per frame, in any order).
fn result(model: &Model<'_>, input: BenchInput, mut times: Vec<f64>) -> BenchResult {
    let frames = times.len();
    times.sort_by(|a, b| a.total_cmp(b));
    let median = percentile(&times, 0.5);
    let frame_ms = 1000.0 / model.blob().features.fps as f64;
    BenchResult {
        kernels: model.kernels().name(),
        input,
        frames,
        per_frame_ms_median: median,
        per_frame_ms_p10: percentile(&times, 0.1),
        per_frame_ms_p90: percentile(&times, 0.9),
        real_time_factor: median / frame_ms,
        arena_bytes: model.arena_len() * 4,
        weights_bytes: model.weight_bytes(),
    }
}

/// How fast this machine reads a model's bytes once: the floor under a frame, which reads
/// every weight once (from whichever cache or memory holds that many bytes).
#[derive(Debug, Clone, Copy)]
pub struct ReadFloor {
    pub bytes: usize,
    /// Best of the timed passes, milliseconds.
    pub ms: f64,
}

impl ReadFloor {
    pub fn gb_per_s(&self) -> f64 {
        self.bytes as f64 / (self.ms * 1e6)
    }
}

/// Times reading `bytes` once (summing them as 64-bit words with the widest loads this CPU
/// has, [`Kernels::sum_words`]), best of `passes` after as many warm-up passes, so that it is
/// the machine's speed for a buffer of that size, as the model's frames find it. (Until the
/// night of 2026-12-21 the sum was compiled for the baseline x86-64, 16-byte loads: that
/// loop ran at 45-66 GB/s on the Zen 4 guest, where 64-byte loads read the same bytes at
/// 73-90.)
pub fn read_floor(bytes: &[u8], passes: usize) -> ReadFloor {
    let passes = passes.max(1);
    let kernels = Kernels::best();
    let mut best = f64::INFINITY;
    for i in 0..2 * passes {
        let t0 = Instant::now();
        std::hint::black_box(kernels.sum_words(std::hint::black_box(bytes)));
        if i >= passes {
            best = best.min(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    ReadFloor {
        bytes: bytes.len(),
        ms: best,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_read_floor_reads_every_byte_of_any_length() {
        for n in [0usize, 1, 63, 64, 65, 4096 + 7] {
            let f = read_floor(&vec![1u8; n], 2);
            assert_eq!(f.bytes, n);
            assert!(f.ms.is_finite() && f.ms >= 0.0, "{n}: {}", f.ms);
            // Each byte counts: one set byte anywhere makes the sum nonzero.
            for i in 0..n {
                let mut b = vec![0u8; n];
                b[i] = 1;
                assert_ne!(Kernels::best().sum_words(&b), 0, "byte {i} of {n}");
            }
        }
    }
}
