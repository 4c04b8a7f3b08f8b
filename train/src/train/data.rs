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
}

/// Where the training loop gets its data from.
pub trait BatchSource {
    fn pose_dim(&self) -> usize;
    /// Control features per frame (27 for the GENEA speech features).
    fn control_dim(&self) -> usize;
    /// A random training batch of `batch` windows; all randomness must come from `rng` so
    /// that a resumed run sees the same batches.
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch;
    /// The held-out batches (deterministic, the same on every call).
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch>;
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
}
