//! How the data is prepared and cut into samples ([`DatasetConfig`]).

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};
use stylegestures::audio::features::stylegestures_mel_config;
use stylegestures_runtime::frontend::MelConfig;
use stylegestures_weights::PadMode;

/// How the data is prepared and cut into samples. [`Default`] gives the StyleGestures / GENEA
/// values (audio resampled to 16 kHz).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetConfig {
    /// Joints whose rotations are the pose features (default [`stylegestures::motion::pose::GENEA_JOINTS`]);
    /// the feature order is the reference order (reverse hierarchy order), not this order.
    pub joints: Vec<String>,
    /// Use the listed joints that the skeleton has instead of requiring all of them.
    pub allow_missing_joints: bool,
    /// Joint renames applied to every BVH as it is read, before the joints are looked up:
    /// the name in the files -> the name in `joints` (see `Bvh::rename_joints`).
    #[serde(default)]
    pub joint_map: std::collections::BTreeMap<String, String>,
    /// A gesture-style feature appended to the control after the mel bands (C = bands + 1),
    /// computed from each file's motion (see `stylegestures::motion::style`).
    #[serde(default)]
    pub style: Option<stylegestures::motion::style::Style>,
    /// Upper body (hip-centric, the GENEA entry) or full body: the reference's full-body
    /// joints ([`stylegestures::motion::pose::FULL_BODY_JOINTS`], which replace `joints`)
    /// plus the root, whose travel becomes six features after the joints
    /// ([`stylegestures::motion::root`]).
    #[serde(default)]
    pub body: stylegestures::motion::root::Body,
    /// Frame rate of both streams (20). BVHs at other rates are brought to it: every k-th
    /// frame for an integer ratio, else resampled (`stylegestures::motion::resample`).
    pub fps: u32,
    /// The audio is resampled to this rate before the mel front end (16000; GENEA audio is
    /// 44.1 kHz). Must be a multiple of `fps` and at least 16 kHz.
    pub sample_rate: u32,
    /// STFT edge padding of the mel front end (Reflect, as librosa's default).
    pub pad: PadMode,
    /// Past pose frames in the conditioning (5).
    pub seqlen: usize,
    /// Future control frames beyond the current one in the conditioning (20).
    pub lookahead: usize,
    /// Window length in frames (120 = 6 s).
    pub window: usize,
    /// Frames between window starts (60 = 50 % overlap).
    pub window_step: usize,
    /// Add a mirrored copy of every training file (not of validation files).
    pub mirror: bool,
    /// Probability that a past-pose slot of the conditioning is zeroed in training batches.
    pub pose_dropout: f32,
    /// The standardised control is multiplied by this (folded into the control scaler, so
    /// the runtime needs nothing new). Below 1 it damps the many speech inputs of the first
    /// RNN layer: with Adam, scaling an input by g scales that input's weight steps by g.
    #[serde(default = "unit_gain")]
    pub control_gain: f32,
    /// Held-out (validation) file names, used when `DIR/heldout.txt` does not exist. `None`: the
    /// last file alphabetically when there are at least two files; `Some(vec![])`: none.
    pub heldout: Option<Vec<String>>,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            joints: stylegestures::motion::pose::GENEA_JOINTS
                .iter()
                .map(|s| s.to_string())
                .collect(),
            allow_missing_joints: false,
            joint_map: Default::default(),
            style: None,
            body: Default::default(),
            fps: 20,
            sample_rate: 16000,
            pad: PadMode::Reflect,
            seqlen: 5,
            lookahead: 20,
            window: 120,
            window_step: 60,
            mirror: true,
            pose_dropout: 0.4,
            control_gain: 1.0,
            heldout: None,
        }
    }
}

impl DatasetConfig {
    /// Target frames per window: `window - seqlen - lookahead` (95 by default).
    pub fn target_frames(&self) -> usize {
        self.window
            .saturating_sub(self.seqlen)
            .saturating_sub(self.lookahead)
    }

    /// Conditioning length for pose dimension `d` and control dimension `c`:
    /// `seqlen * d + (seqlen + 1 + lookahead) * c` (927 for 45 and 27).
    pub fn cond_dim(&self, d: usize, c: usize) -> usize {
        self.seqlen * d + (self.seqlen + 1 + self.lookahead) * c
    }

    /// The mel front-end configuration: the StyleGestures recipe at `sample_rate`, hop
    /// `sample_rate / fps`.
    pub fn mel_config(&self) -> Result<MelConfig> {
        if self.fps == 0 || !self.sample_rate.is_multiple_of(self.fps) {
            bail!(
                "sample rate {} Hz is not a multiple of the frame rate {} fps",
                self.sample_rate,
                self.fps
            );
        }
        let mut cfg = stylegestures_mel_config(self.sample_rate, self.pad)?;
        cfg.hop = (self.sample_rate / self.fps) as usize;
        Ok(cfg)
    }

    /// Checks the window geometry and the dropout rate.
    pub fn validate(&self) -> Result<()> {
        if self.fps == 0 {
            bail!("frame rate must be positive");
        }
        if self.window_step == 0 {
            bail!("window step must be positive");
        }
        if self.seqlen + self.lookahead >= self.window {
            bail!(
                "window of {} frames leaves no target frames with seqlen {} and lookahead {}",
                self.window,
                self.seqlen,
                self.lookahead
            );
        }
        if !(0.0..=1.0).contains(&self.pose_dropout) {
            bail!("pose dropout {} is not in [0, 1]", self.pose_dropout);
        }
        if !(self.control_gain.is_finite() && self.control_gain > 0.0) {
            bail!("control gain {} must be positive", self.control_gain);
        }
        Ok(())
    }
}

fn unit_gain() -> f32 {
    1.0
}
