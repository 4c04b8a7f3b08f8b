//! Per-frame synthesis latency of a model, one thread, batch 1, after warm-up.

use anyhow::Result;
use serde_json::json;
use std::time::Instant;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_runtime::{Model, Synthesizer};

/// Timing figures of one benchmark run.
#[derive(Debug, Clone)]
pub struct BenchResult {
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
            "frames": self.frames,
            "per_frame_ms_median": self.per_frame_ms_median,
            "per_frame_ms_p10": self.per_frame_ms_p10,
            "per_frame_ms_p90": self.per_frame_ms_p90,
            "real_time_factor": self.real_time_factor,
            "arena_bytes": self.arena_bytes,
            "weights_bytes": self.weights_bytes,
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

/// Times `frames` generated frames (after `warmup` more) on random standardised control.
pub fn bench(model: &Model<'_>, frames: usize, warmup: usize) -> Result<BenchResult> {
    let s = *model.sizes();
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(model, &mut arena, 1).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut rng = Pcg32::new(99);
    let mut spare = None;
    let mut control = vec![0f32; s.control];
    let mut times = Vec::with_capacity(frames);
    let mut sink = |_p: stylegestures_runtime::PoseFrame<'_>| {};
    // Fill the window so that every timed push generates a frame.
    let lead = s.seqlen + s.lookahead + warmup;
    for i in 0..lead + frames {
        control.iter_mut().for_each(|c| *c = rng.normal(&mut spare));
        let t0 = Instant::now();
        synth
            .push_control(&control, &mut sink)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        if i >= lead {
            times.push(dt);
        }
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let median = percentile(&times, 0.5);
    let frame_ms = 1000.0 / model.blob().features.fps as f64;
    Ok(BenchResult {
        frames,
        per_frame_ms_median: median,
        per_frame_ms_p10: percentile(&times, 0.1),
        per_frame_ms_p90: percentile(&times, 0.9),
        real_time_factor: median / frame_ms,
        arena_bytes: model.arena_len() * 4,
        weights_bytes: model.weight_bytes(),
    })
}
