//! The data interface of the training loop, so that it does not depend on the dataset module.

use stylegestures_runtime::rng::Pcg32;

/// One batch of training windows, channels first as in the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainBatch {
    pub batch: usize,
    pub frames: usize,
    pub pose_dim: usize,
    pub cond_dim: usize,
    /// `[B, D, T]`
    pub x: Vec<f32>,
    /// `[B, cond, T]`; the first `seqlen * pose_dim` channels are the past poses (oldest
    /// first), then the control window. Deliver it UNMASKED: the training loop applies the
    /// pose dropout itself (with its own, checkpointed, generator).
    pub cond: Vec<f32>,
}

impl TrainBatch {
    pub fn check(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.x.len() == self.batch * self.pose_dim * self.frames,
            "TrainBatch: x has {} values, expected B*D*T = {}*{}*{}",
            self.x.len(),
            self.batch,
            self.pose_dim,
            self.frames
        );
        anyhow::ensure!(
            self.cond.len() == self.batch * self.cond_dim * self.frames,
            "TrainBatch: cond has {} values, expected B*cond*T = {}*{}*{}",
            self.cond.len(),
            self.batch,
            self.cond_dim,
            self.frames
        );
        anyhow::ensure!(self.batch > 0 && self.frames > 0, "TrainBatch is empty");
        Ok(())
    }

    /// The batch cut into `parts` consecutive groups of items, as equal as possible (the
    /// first ones one item larger); fewer parts when there are fewer items.
    pub fn split(&self, parts: usize) -> Vec<TrainBatch> {
        let parts = parts.clamp(1, self.batch.max(1));
        let (xs, cs) = (self.pose_dim * self.frames, self.cond_dim * self.frames);
        let mut out = Vec::with_capacity(parts);
        let mut start = 0;
        for i in 0..parts {
            let n = self.batch / parts + usize::from(i < self.batch % parts);
            out.push(TrainBatch {
                batch: n,
                frames: self.frames,
                pose_dim: self.pose_dim,
                cond_dim: self.cond_dim,
                x: self.x[start * xs..(start + n) * xs].to_vec(),
                cond: self.cond[start * cs..(start + n) * cs].to_vec(),
            });
            start += n;
        }
        out
    }
}

/// Where the training loop gets its data from.
/// `Sync`: training may run on a thread pool (the config's `threads`).
pub trait BatchSource: Sync {
    fn pose_dim(&self) -> usize;
    /// Control features per frame (27 for the GENEA speech features).
    fn control_dim(&self) -> usize;
    /// A random training batch of `batch` windows; all randomness must come from `rng` so
    /// that a resumed run sees the same batches.
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch;
    /// The held-out batches (deterministic, the same on every call).
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch>;
    /// Per pose channel, the standard deviation of the change from one frame to the next in
    /// the training data (the unit of `pose_noise`).
    fn pose_step_std(&self) -> Vec<f32>;
    /// How many of each control frame's channels, from the first, are speech features that
    /// `control_noise` perturbs: all of them by default; a style channel after the mel bands is
    /// not speech, and a source whose control is zeroed (an ablation) has none.
    fn speech_channels(&self) -> usize {
        self.control_dim()
    }
    /// The speech channels' log-mel units and silence, for [`apply_noise_floor`]; `None`
    /// where they are not log-mel bands (random data) or are zeroed.
    fn noise_floor(&self) -> Option<NoiseFloor> {
        None
    }
}

/// The log-mel units of a source's speech channels (the first `mean.len()` of each control
/// frame): a batch value `v` is the natural-log mel power `v * std + mean`, and `silence` is
/// the data's silence frame (its quietest frames) in those log units.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFloor {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    pub silence: Vec<f32>,
}

/// Raises the noise floor of each window's speech channels by `U(0, max_db)` dB, one draw per
/// item (no draws when `max_db` is 0): the silence spectrum that many dB louder is added in
/// power to every control frame of the window, `ln(e^x + e^(silence + g))` in the features'
/// natural-log units. Frames well above the floor (speech) barely change; pauses become the
/// pauses of a louder room.
pub fn apply_noise_floor(
    b: &mut TrainBatch,
    seqlen: usize,
    control_dim: usize,
    floor: &NoiseFloor,
    max_db: f64,
    rng: &mut Pcg32,
) {
    let speech = floor
        .mean
        .len()
        .min(floor.std.len())
        .min(floor.silence.len());
    if max_db <= 0.0 || speech == 0 || control_dim == 0 {
        return;
    }
    let first = seqlen * b.pose_dim;
    let t = b.frames;
    for item in 0..b.batch {
        // dB of power to natural-log units: ln(10) / 10 per dB.
        let raise = (rng.uniform() as f64 * max_db * std::f64::consts::LN_10 / 10.0) as f32;
        for row in first..b.cond_dim {
            let c = (row - first) % control_dim;
            if c >= speech {
                continue;
            }
            let (mean, sd) = (floor.mean[c], floor.std[c]);
            let noise = floor.silence[c] + raise;
            let at = (item * b.cond_dim + row) * t;
            for v in &mut b.cond[at..at + t] {
                let x = *v * sd + mean;
                let (hi, lo) = if x > noise { (x, noise) } else { (noise, x) };
                *v = (hi + (lo - hi).exp().ln_1p() - mean) / sd;
            }
        }
    }
}

/// Adds `k * step_std[c] * N(0, 1)` to every past-pose value of `cond` (channel `c` of each
/// of the `seqlen` slots), one draw per value in (item, slot, channel, frame) order; no draws
/// when `k` is 0. `step_std` has one value per pose channel (the training loop checks).
pub fn apply_pose_noise(
    b: &mut TrainBatch,
    seqlen: usize,
    k: f64,
    step_std: &[f32],
    rng: &mut Pcg32,
) {
    if k <= 0.0 || step_std.len() != b.pose_dim {
        return;
    }
    let (d, t) = (b.pose_dim, b.frames);
    let mut spare = None;
    for item in 0..b.batch {
        for slot in 0..seqlen {
            for (c, &sd) in step_std.iter().enumerate() {
                let row = (item * b.cond_dim + slot * d + c) * t;
                let scale = (k * sd as f64) as f32;
                for v in &mut b.cond[row..row + t] {
                    *v += scale * rng.normal(&mut spare);
                }
            }
        }
    }
}

/// Sets the control window (every channel after the `seqlen` past poses) of every item and
/// frame to zero: what a `--zero-control` run sees. No random draws.
pub fn zero_control_window(b: &mut TrainBatch, seqlen: usize) {
    let (past, frames, cond_dim) = (seqlen * b.pose_dim, b.frames, b.cond_dim);
    for (_, row) in b
        .cond
        .chunks_exact_mut(frames.max(1))
        .enumerate()
        .filter(|(i, _)| i % cond_dim.max(1) >= past)
    {
        row.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// Adds one offset `k * N(0, 1)` per (item, pose channel) to that channel's value in every
/// past-pose slot and frame of the item's window, drawn in (item, channel) order; no draws
/// when `k` is 0. The poses are standardised, so `k` is in units of each channel's std.
pub fn apply_pose_offset_noise(b: &mut TrainBatch, seqlen: usize, k: f64, rng: &mut Pcg32) {
    if k <= 0.0 {
        return;
    }
    let (d, t) = (b.pose_dim, b.frames);
    let mut spare = None;
    for item in 0..b.batch {
        for c in 0..d {
            let offset = k as f32 * rng.normal(&mut spare);
            for slot in 0..seqlen {
                let row = (item * b.cond_dim + slot * d + c) * t;
                for v in &mut b.cond[row..row + t] {
                    *v += offset;
                }
            }
        }
    }
}

/// Zeroes each of the `seqlen` past-pose slots of `cond` independently per (item, slot,
/// frame) with probability `p` (the reference's data "dropout"; control is never masked).
pub fn apply_pose_dropout(b: &mut TrainBatch, seqlen: usize, p: f64, rng: &mut Pcg32) {
    if p <= 0.0 {
        return;
    }
    let (d, t) = (b.pose_dim, b.frames);
    for item in 0..b.batch {
        for slot in 0..seqlen {
            for f in 0..t {
                if (rng.uniform() as f64) < p {
                    for c in 0..d {
                        let ch = slot * d + c;
                        b.cond[(item * b.cond_dim + ch) * t + f] = 0.0;
                    }
                }
            }
        }
    }
}

/// Seed of the validation masks: fixed and independent of the run's seed and generator, so
/// every validation of a run, and every run on the same data, is scored on the same masks
/// (and validating does not change the training batches).
pub const VALIDATION_MASK_SEED: u64 = 0;

/// Applies the pose dropout of training to held-out batches, from a PCG32 seeded with
/// `seed` (the masks depend only on the seed and the window list). The reference validates
/// with the same dropout as it trains (its validation set is built with `Data.dropout`).
pub fn mask_validation_batches(batches: &mut [TrainBatch], seqlen: usize, p: f64, seed: u64) {
    let mut rng = Pcg32::new(seed);
    for b in batches {
        apply_pose_dropout(b, seqlen, p, &mut rng);
    }
}

/// A synthetic source of random data (normal x and cond), for benchmarks and tests.
pub struct RandomSource {
    pub pose_dim: usize,
    pub control_dim: usize,
    pub cond_dim: usize,
    pub frames: usize,
}

impl RandomSource {
    pub fn batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        let mut spare = None;
        let x = (0..batch * self.pose_dim * self.frames)
            .map(|_| rng.normal(&mut spare))
            .collect();
        let cond = (0..batch * self.cond_dim * self.frames)
            .map(|_| rng.normal(&mut spare))
            .collect();
        TrainBatch {
            batch,
            frames: self.frames,
            pose_dim: self.pose_dim,
            cond_dim: self.cond_dim,
            x,
            cond,
        }
    }
}

impl BatchSource for RandomSource {
    fn pose_dim(&self) -> usize {
        self.pose_dim
    }
    fn control_dim(&self) -> usize {
        self.control_dim
    }
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        self.batch(rng, batch)
    }
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch> {
        let mut rng = Pcg32::new(0x0056_414c_4944);
        vec![self.batch(&mut rng, batch)]
    }
    fn pose_step_std(&self) -> Vec<f32> {
        // Differences of independent standard normals.
        vec![std::f32::consts::SQRT_2; self.pose_dim]
    }
}

/// Adds `scale * N(0, 1)` to the first `speech` channels of every control frame in `cond`
/// (after the `seqlen` past-pose slots come the window's control frames, `control_dim`
/// channels each), one draw per value in (item, channel, frame) order; no draws when `scale`
/// or `speech` is 0.
pub fn apply_control_noise(
    b: &mut TrainBatch,
    seqlen: usize,
    control_dim: usize,
    speech: usize,
    scale: f64,
    rng: &mut Pcg32,
) {
    if scale <= 0.0 || speech == 0 || control_dim == 0 {
        return;
    }
    let (first, t) = (seqlen * b.pose_dim, b.frames);
    let mut spare = None;
    for item in 0..b.batch {
        for row in first..b.cond_dim {
            if (row - first) % control_dim >= speech {
                continue;
            }
            let at = (item * b.cond_dim + row) * t;
            for v in &mut b.cond[at..at + t] {
                *v += scale as f32 * rng.normal(&mut spare);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(rng: &mut Pcg32) -> TrainBatch {
        RandomSource {
            pose_dim: 3,
            control_dim: 2,
            cond_dim: 2 * 3 + 2 * 2,
            frames: 500,
        }
        .batch(rng, 4)
    }

    #[test]
    fn pose_noise_perturbs_only_the_past_poses_by_the_asked_amount() {
        let clean = batch(&mut Pcg32::new(1));
        let step_std = [0.5f32, 1.0, 2.0];
        let mut noisy = clean.clone();
        let mut rng = Pcg32::new(2);
        apply_pose_noise(&mut noisy, 2, 0.3, &step_std, &mut rng);
        assert_eq!(noisy.x, clean.x, "the target must stay clean");
        let t = clean.frames;
        for item in 0..clean.batch {
            for row in 0..clean.cond_dim {
                let at = (item * clean.cond_dim + row) * t;
                let d: Vec<f64> = (at..at + t)
                    .map(|i| (noisy.cond[i] - clean.cond[i]) as f64)
                    .collect();
                let sd = (d.iter().map(|v| v * v).sum::<f64>() / t as f64).sqrt();
                if row < 2 * 3 {
                    // 500 draws: the sample sd is within ~3% (1 / sqrt(2 * 500)) of the
                    // asked one; 15% is five of those.
                    let want = 0.3 * step_std[row % 3] as f64;
                    assert!(
                        (sd - want).abs() < 0.15 * want,
                        "row {row}: sd {sd}, want {want}"
                    );
                } else {
                    assert_eq!(sd, 0.0, "control row {row} changed");
                }
            }
        }
        // No noise asked: nothing changes and nothing is drawn.
        let mut same = clean.clone();
        let mut quiet = Pcg32::new(3);
        apply_pose_noise(&mut same, 2, 0.0, &step_std, &mut quiet);
        assert_eq!(same.cond, clean.cond);
        assert_eq!(quiet.to_state(), Pcg32::new(3).to_state());
    }

    #[test]
    fn control_noise_perturbs_only_the_control_by_the_asked_amount() {
        let clean = batch(&mut Pcg32::new(1));
        let (d, seqlen, t) = (3, 2, clean.frames);
        // Control frames of 2 channels, the second not speech (as a style channel).
        let (c, speech) = (2, 1);
        assert_eq!((clean.cond_dim - seqlen * d) % c, 0);
        let mut noisy = clean.clone();
        apply_control_noise(&mut noisy, seqlen, c, speech, 0.4, &mut Pcg32::new(2));
        assert_eq!(noisy.x, clean.x, "the target must stay clean");
        let mut diffs = Vec::new();
        for item in 0..clean.batch {
            for row in 0..clean.cond_dim {
                let at = (item * clean.cond_dim + row) * t;
                let diff = (at..at + t).map(|i| (noisy.cond[i] - clean.cond[i]) as f64);
                if row < seqlen * d || (row - seqlen * d) % c >= speech {
                    assert!(diff.into_iter().all(|v| v == 0.0), "row {row} changed");
                } else {
                    diffs.extend(diff);
                }
            }
        }
        // Thousands of draws: the sample sd is within a few percent of the asked 0.4.
        let sd = (diffs.iter().map(|v| v * v).sum::<f64>() / diffs.len() as f64).sqrt();
        assert!(
            diffs.len() > 1000 && (sd - 0.4).abs() < 0.04,
            "{} draws, sd {sd}",
            diffs.len()
        );
        let mut same = clean.clone();
        let mut quiet = Pcg32::new(3);
        apply_control_noise(&mut same, seqlen, c, speech, 0.0, &mut quiet);
        apply_control_noise(&mut same, seqlen, c, 0, 0.4, &mut quiet);
        assert_eq!(same.cond, clean.cond);
        assert_eq!(quiet.to_state(), Pcg32::new(3).to_state());
    }

    #[test]
    fn pose_offset_noise_shifts_each_window_and_channel_by_one_amount() {
        let clean = batch(&mut Pcg32::new(1));
        let (d, seqlen, t) = (3, 2, clean.frames);
        let mut shifted = clean.clone();
        apply_pose_offset_noise(&mut shifted, seqlen, 0.5, &mut Pcg32::new(2));
        assert_eq!(shifted.x, clean.x, "the target must stay clean");
        let mut offsets = Vec::new();
        for item in 0..clean.batch {
            for row in 0..clean.cond_dim {
                let at = (item * clean.cond_dim + row) * t;
                let diff: Vec<f32> = (at..at + t)
                    .map(|i| shifted.cond[i] - clean.cond[i])
                    .collect();
                if row < seqlen * d {
                    // The same channel in every slot, and every frame, has the same offset
                    // (up to the rounding of adding it to different values).
                    let first = (item * clean.cond_dim + row % d) * t;
                    let want = shifted.cond[first] - clean.cond[first];
                    assert!(diff.iter().all(|v| (v - want).abs() < 1e-5), "row {row}");
                    if row < d {
                        offsets.push(want as f64);
                    }
                } else {
                    assert!(diff.iter().all(|&v| v == 0.0), "control row {row} changed");
                }
            }
        }
        // 12 offsets of sd 0.5: all nonzero and within 5 sd (a failure odds of ~1e-5).
        assert_eq!(offsets.len(), clean.batch * d);
        assert!(
            offsets.iter().all(|&o| o != 0.0 && o.abs() < 2.5),
            "{offsets:?}"
        );
        let mut same = clean.clone();
        let mut quiet = Pcg32::new(3);
        apply_pose_offset_noise(&mut same, seqlen, 0.0, &mut quiet);
        assert_eq!(same.cond, clean.cond);
        assert_eq!(quiet.to_state(), Pcg32::new(3).to_state());
    }

    #[test]
    fn noise_floor_adds_room_noise_to_the_speech_channels_only() {
        // Two control channels, one of them speech: log power x = 2 v - 10, silence at -12.
        let floor = NoiseFloor {
            mean: vec![-10.0],
            std: vec![2.0],
            silence: vec![-12.0],
        };
        let mut clean = batch(&mut Pcg32::new(1));
        // A pause at the silence level in frame 0 of every row, loud speech in frame 1.
        let t = clean.frames;
        for item in 0..clean.batch {
            for row in 0..clean.cond_dim {
                let at = (item * clean.cond_dim + row) * t;
                clean.cond[at] = -1.0; // x = -12
                clean.cond[at + 1] = 4.0; // x = -2, 10 nats (43 dB) above the floor
            }
        }
        let mut same = clean.clone();
        let mut quiet = Pcg32::new(3);
        apply_noise_floor(&mut same, 2, 2, &floor, 0.0, &mut quiet);
        assert_eq!(same.cond, clean.cond);
        assert_eq!(
            quiet.next_u32(),
            Pcg32::new(3).next_u32(),
            "no draws at 0 dB"
        );

        let mut noisy = clean.clone();
        let max_db = 12.0;
        apply_noise_floor(&mut noisy, 2, 2, &floor, max_db, &mut Pcg32::new(3));
        assert_eq!(noisy.x, clean.x, "the target is untouched");
        let mut draws = Pcg32::new(3);
        for item in 0..clean.batch {
            let raise = draws.uniform() as f64 * max_db * std::f64::consts::LN_10 / 10.0;
            for row in 0..clean.cond_dim {
                let at = (item * clean.cond_dim + row) * t;
                let (a, b) = (&clean.cond[at..at + t], &noisy.cond[at..at + t]);
                if row < 2 * 3 || (row - 6) % 2 == 1 {
                    assert_eq!(
                        a, b,
                        "row {row}: past poses and the non-speech channel stay"
                    );
                    continue;
                }
                // The pause: ln(e^-12 + e^(-12 + raise)), in standardised units.
                let pause = ((-12f64).exp() + (-12.0 + raise).exp()).ln();
                let want = (pause + 10.0) / 2.0;
                assert!(
                    (b[0] as f64 - want).abs() < 1e-5,
                    "row {row}: {} want {want}",
                    b[0]
                );
                // Speech 10 nats above: moves by at most e^(raise - 10) nats.
                assert!(((b[1] - a[1]) as f64) < 0.5 * (raise - 10.0).exp() + 1e-6);
                // Adding power never lowers a band.
                assert!(a.iter().zip(b).all(|(x, y)| y >= x), "row {row}");
            }
        }
    }
}
