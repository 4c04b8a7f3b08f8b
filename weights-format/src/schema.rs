//! The blob's structure. Field order is the wire order (postcard); any change to it is a
//! new [`FORMAT_VERSION`]. A version adds sections after the last one, so that a reader of
//! version N also reads every older version: version 1 ends with [`Blob::notes`]; version 2
//! appends [`SynthesisDefaults`] and the [`CouplingScale`]; version 3 the optional
//! [`StyleChannel`]; version 4 the optional [`RootMotion`]. Version 5 adds no section: it
//! stores every tensor payload aligned to [`PAYLOAD_ALIGN`](crate::PAYLOAD_ALIGN) bytes
//! (`align.rs`). Version 6 appends the optional start pose ([`Blob::start_pose`]). Version 7
//! adds no section: it allows int8 matrices interleaved per four rows
//! ([`TensorData::I8Rows4`](crate::TensorData::I8Rows4)).

use crate::{crc32, Error, Result, Tensor};
use serde::{Deserialize, Serialize};

/// First four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"SGW\x01";
/// The format version this build writes; it reads this one and every older one.
pub const FORMAT_VERSION: u16 = 7;
/// The oldest format version this build reads.
pub const OLDEST_FORMAT_VERSION: u16 = 1;
/// Most flow steps a blob may hold (the GENEA entry has 16).
pub const MAX_STEPS: usize = 32;
/// Most RNN layers per coupling network (StyleGestures always uses 2).
pub const MAX_LAYERS: usize = 4;

/// The recurrent cell of the coupling networks (PyTorch gate order and equations).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellType {
    Lstm,
    Gru,
}

impl CellType {
    /// Gate blocks per cell: rows of `w_ih` are `gates * hidden`.
    pub fn gates(self) -> usize {
        match self {
            CellType::Lstm => 4,
            CellType::Gru => 3,
        }
    }
}

/// The latent prior.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub enum Prior {
    Normal,
    /// Multivariate Student-t with `df` degrees of freedom (Studentising flow).
    StudentT {
        df: f32,
    },
}

/// How librosa's centred STFT pads the signal ends.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PadMode {
    /// Zeros (librosa >= 0.10 default).
    Constant,
    /// Mirror without the edge sample (librosa < 0.10, what StyleGestures used in 2020).
    Reflect,
}

/// Model dimensions; every tensor shape follows from these.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Dims {
    /// Pose features per frame (D, 45).
    pub pose_dim: u16,
    /// Control features per frame (C, 27).
    pub control_dim: u16,
    /// Past poses in the conditioning (L, 5).
    pub seqlen: u16,
    /// Future control frames in the conditioning (F, 20).
    pub lookahead: u16,
    /// Flow steps (K).
    pub flow_steps: u16,
    /// Hidden units per RNN layer (H).
    pub hidden: u32,
    /// RNN layers per coupling network.
    pub layers: u16,
    pub cell: CellType,
    pub prior: Prior,
}

/// How control features are made from audio, and what the features are called.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Features<'a> {
    /// Frames per second of both streams (20).
    pub fps: u16,
    /// Audio rate the model's features were made at; other input is resampled to it.
    pub sample_rate: u32,
    pub n_fft: u32,
    /// Samples per frame: `sample_rate / fps`.
    pub hop: u32,
    pub n_mels: u16,
    pub fmin: f32,
    pub fmax: f32,
    pub pad: PadMode,
    /// Mel power is floored at this before the log (librosa gives -inf on digital silence).
    pub power_floor: f32,
    /// One name per pose feature, newline separated (e.g. `RightHand.x`); may be empty.
    pub pose_names: &'a str,
    /// One name per control feature, newline separated; may be empty.
    pub control_names: &'a str,
}

/// Standardisation: `standardised = (raw - mean) / std`, per feature.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Scalers<'a> {
    #[serde(borrow)]
    pub pose_mean: Tensor<'a>,
    #[serde(borrow)]
    pub pose_std: Tensor<'a>,
    #[serde(borrow)]
    pub control_mean: Tensor<'a>,
    #[serde(borrow)]
    pub control_std: Tensor<'a>,
    /// The standardised control frame of silence, used to pad the end of the input.
    #[serde(borrow)]
    pub silence: Tensor<'a>,
}

/// One recurrent layer, PyTorch layout: `w_ih` is `[gates*H, in]`, `w_hh` `[gates*H, H]`.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct RnnLayer<'a> {
    #[serde(borrow)]
    pub w_ih: Tensor<'a>,
    #[serde(borrow)]
    pub w_hh: Tensor<'a>,
    #[serde(borrow)]
    pub b_ih: Tensor<'a>,
    #[serde(borrow)]
    pub b_hh: Tensor<'a>,
}

/// The forward-direction parameters of a step (for likelihoods; synthesis does not need them).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct ForwardStep<'a> {
    #[serde(borrow)]
    pub actnorm_bias: Tensor<'a>,
    #[serde(borrow)]
    pub actnorm_logs: Tensor<'a>,
    /// The 1x1 map `W = P L (U + diag(sign exp(log_s)))`, `[D, D]`.
    #[serde(borrow)]
    pub weight: Tensor<'a>,
    /// `sum(log_s)`: the map's log-determinant per frame.
    pub weight_logdet: f32,
}

/// One flow step, stored for the reverse direction.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Step<'a> {
    /// `[D, D]`: `diag(exp(-logs)) W^-1`, the 1x1 map's inverse and ActNorm folded.
    #[serde(borrow)]
    pub inverse: Tensor<'a>,
    /// `[D]`: `-bias` of the ActNorm; `x = inverse z + inverse_bias`.
    #[serde(borrow)]
    pub inverse_bias: Tensor<'a>,
    #[serde(borrow)]
    pub layers: heapless::Vec<RnnLayer<'a>, MAX_LAYERS>,
    /// `[2*(D - D/2), H]`: even rows shift, odd rows scale (before `sigmoid(. + 2)`).
    #[serde(borrow)]
    pub out_w: Tensor<'a>,
    #[serde(borrow)]
    pub out_b: Tensor<'a>,
    #[serde(borrow)]
    pub forward: Option<ForwardStep<'a>>,
}

impl<'a> Step<'a> {
    /// The step's matrices (what a kernel multiplies, as opposed to its vectors): the inverse,
    /// each layer's `w_ih` and `w_hh`, the output layer and, if present, the forward weight.
    pub fn matrices(&self) -> impl Iterator<Item = &Tensor<'a>> {
        let layers = self.layers.iter().flat_map(|l| [&l.w_ih, &l.w_hh]);
        [&self.inverse, &self.out_w]
            .into_iter()
            .chain(layers)
            .chain(self.forward.as_ref().map(|f| &f.weight))
    }
}

/// Enough of a BVH skeleton to write motion: the HIERARCHY section, the frame time, the
/// value of every channel where the pose does not set it, and which channels the pose sets.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Skeleton<'a> {
    /// The BVH text from `HIERARCHY` up to (not including) `MOTION`.
    pub hierarchy: &'a str,
    /// Seconds per frame of the written motion.
    pub frame_time: f32,
    /// `[channels, 1]`: every channel's value in a neutral frame.
    #[serde(borrow)]
    pub constant_frame: Tensor<'a>,
    /// Joint names whose rotation the pose sets, newline separated, in pose order: pose
    /// features `3i..3i+3` are joint `i`'s exponential map (x, y, z, radians).
    pub pose_joints: &'a str,
}

/// How to synthesise when the caller does not say (format version 2; a version-1 blob reads
/// as [`SynthesisDefaults::default`]).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct SynthesisDefaults {
    /// Latent temperature (scale of the sampled noise): 1 samples the learnt distribution,
    /// 0 gives its mode. Finite and in `0..=MAX_TEMPERATURE`.
    pub temperature: f32,
}

/// How the affine couplings turn their network's output `h` into a scale (format version 2;
/// a version-1 blob reads as [`CouplingScale::Sigmoid`]). Training: `z2 = (x2 + shift) *
/// scale`; synthesis: `x2 = z2 / scale - shift`.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub enum CouplingScale {
    /// The reference: `sigmoid(h + 2) + 1e-6`, below 1, so in the generative direction a
    /// coupling can only widen the distribution its input had.
    #[default]
    Sigmoid,
    /// `exp(bound * tanh(h / bound))`: 1 at `h = 0`, between `e^-bound` and `e^bound`, so a
    /// coupling can narrow as well as widen (an extension of the reference).
    Exp { bound: f32 },
}

/// What a style control channel measures (StyleGestures' MG-H, MG-V, MG-R: hand height,
/// hand speed, hands' distance from the body's vertical axis, each a 4 s moving mean).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
pub enum StyleKind {
    Height,
    Velocity,
    Radius,
    /// Imported from an original checkpoint: which one is not recorded there.
    Unknown,
}

/// Quantile levels a [`StyleChannel`] records: 0%, 5%, ..., 100%.
pub const STYLE_QUANTILES: usize = 21;

/// A gesture-style value appended to every control frame, after the mel bands (format
/// version 3; older blobs read as `None`). The runtime fills it with the value the caller
/// sets, standardised with the last control scaler.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct StyleChannel {
    pub kind: StyleKind,
    /// The training values' quantiles at 0%, 5%, ..., 100%, in the feature's own units,
    /// finite and non-decreasing; `None` where unknown (imported models).
    pub quantiles: Option<[f32; STYLE_QUANTILES]>,
}

impl StyleChannel {
    /// The training value at quantile `q` (0 to 1), linear between the recorded 5% steps;
    /// `None` without quantiles or for `q` outside 0..=1.
    pub fn value_at_quantile(&self, q: f32) -> Option<f32> {
        let table = self.quantiles.as_ref()?;
        if !(0.0..=1.0).contains(&q) {
            return None;
        }
        let x = q * (STYLE_QUANTILES - 1) as f32;
        // x is in 0..=20, so both indices are within the table.
        let i = (x as usize).min(STYLE_QUANTILES - 2);
        let (lo, hi) = (*table.get(i)?, *table.get(i + 1)?);
        Some(lo + (hi - lo) * (x - i as f32))
    }
}

/// How a full-body pose carries the root's travel over the floor (format version 4; older
/// blobs read as `None`: hip-centric motion, the root fixed). As the reference's
/// `pos_rot_deltas`: the root's floor-plane trajectory is smoothed, and its heading (the
/// smoothed facing direction about +Y); the pose then holds the root's rotation relative to
/// the heading (among the skeleton's pose joints, as an exponential map), the root's
/// position relative to the trajectory in the heading frame, and the trajectory's
/// per-frame motion. Synthesis integrates the motion back into world position and heading.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
pub struct RootMotion {
    /// Index of the root joint among the skeleton's `pose_joints`.
    pub joint: u16,
    /// First of three pose features: the root's (x, y, z) relative to its smoothed floor
    /// trajectory, in the heading frame, skeleton units.
    pub offset: u16,
    /// First of three pose features: the trajectory's floor velocity in the heading frame
    /// (x, z, skeleton units per frame) and the heading's change (radians per frame, about +Y).
    pub velocity: u16,
}

/// The largest bound of [`CouplingScale::Exp`].
pub const MAX_COUPLING_BOUND: f32 = 10.0;

/// The largest default temperature a blob may hold (beyond about 1.5 samples are noise).
pub const MAX_TEMPERATURE: f32 = 4.0;

impl Default for SynthesisDefaults {
    fn default() -> Self {
        SynthesisDefaults { temperature: 1.0 }
    }
}

/// A whole weight blob.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Blob<'a> {
    pub magic: [u8; 4],
    pub version: u16,
    pub dims: Dims,
    #[serde(borrow)]
    pub features: Features<'a>,
    #[serde(borrow)]
    pub scalers: Scalers<'a>,
    #[serde(borrow)]
    pub steps: heapless::Vec<Step<'a>, MAX_STEPS>,
    #[serde(borrow)]
    pub skeleton: Option<Skeleton<'a>>,
    /// Free text: provenance, and what is missing (e.g. "identity scalers").
    pub notes: &'a str,
    /// Version 2's section, with [`coupling`](Self::coupling). Not part of the derived
    /// encoding: it is (de)coded after the version-1 fields, and only for version >= 2 (see
    /// the module docs).
    #[serde(skip)]
    pub synthesis: SynthesisDefaults,
    #[serde(skip)]
    pub coupling: CouplingScale,
    /// Version 3's section: the style channel, if the control has one.
    #[serde(skip)]
    pub style: Option<StyleChannel>,
    /// Version 4's section: the root's travel, for full-body poses.
    #[serde(skip)]
    pub root: Option<RootMotion>,
    /// Version 6's section: the standardised pose `[D]` synthesis starts from (the past-pose
    /// window before the first generated frame, and the first L output frames). A trained
    /// model records its data's rest pose here; `None` (imported and older blobs) starts
    /// from the mean pose, zeros, as the reference code's zero-filled history does.
    #[serde(skip)]
    pub start_pose: Option<Tensor<'a>>,
}

impl<'a> Blob<'a> {
    /// Decodes and validates a blob. Never panics; every problem is an [`Error`].
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self> {
        Self::from_bytes_with_sizes(bytes).map(|(blob, _)| blob)
    }

    /// As [`from_bytes`](Self::from_bytes), also returning the sizes validation derived.
    pub fn from_bytes_with_sizes(bytes: &'a [u8]) -> Result<(Self, crate::ModelSizes)> {
        if bytes.len() < MAGIC.len() + 1 + 4 {
            return Err(Error::TooShort);
        }
        if bytes[..4] != MAGIC {
            return Err(Error::BadMagic);
        }
        // The version is checked before the checksum so an old file says so.
        let (version, _) =
            postcard::take_from_bytes::<u16>(&bytes[4..]).map_err(|_| Error::TooShort)?;
        if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(Error::UnsupportedVersion(version));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        if crc32(body) != stored {
            return Err(Error::ChecksumMismatch);
        }
        let mut blob = Self::decode_body(body)?;
        if blob.version >= crate::ALIGNED_SINCE_VERSION {
            crate::align::strip_padding(&mut blob, bytes)?;
        }
        let sizes = blob.validate()?;
        Ok((blob, sizes))
    }

    /// The blob as stored between the version-1 fields' start and the checksum: the derived
    /// fields, then each later version's section. Payloads stay as stored (padded in version 5).
    fn decode_body(body: &'a [u8]) -> Result<Self> {
        let (mut blob, mut rest) =
            postcard::take_from_bytes::<Blob<'a>>(body).map_err(|_| Error::Decode)?;
        if blob.version >= 2 {
            let ((synthesis, coupling), after) =
                postcard::take_from_bytes::<(SynthesisDefaults, CouplingScale)>(rest)
                    .map_err(|_| Error::Decode)?;
            blob.synthesis = synthesis;
            blob.coupling = coupling;
            rest = after;
        }
        if blob.version >= 3 {
            let (style, after) = postcard::take_from_bytes::<Option<StyleChannel>>(rest)
                .map_err(|_| Error::Decode)?;
            blob.style = style;
            rest = after;
        }
        if blob.version >= 4 {
            let (root, after) =
                postcard::take_from_bytes::<Option<RootMotion>>(rest).map_err(|_| Error::Decode)?;
            blob.root = root;
            rest = after;
        }
        if blob.version >= 6 {
            let (start, after) =
                postcard::take_from_bytes::<Option<Tensor<'a>>>(rest).map_err(|_| Error::Decode)?;
            blob.start_pose = start;
            rest = after;
        }
        if !rest.is_empty() {
            return Err(Error::TrailingBytes);
        }
        Ok(blob)
    }

    /// Encodes the blob with its checksum, after validating it. From version 5 on, every
    /// payload is stored aligned (see `align.rs`).
    #[cfg(feature = "alloc")]
    pub fn to_vec(&self) -> Result<alloc::vec::Vec<u8>> {
        self.validate()?;
        let mut out = if self.version >= crate::ALIGNED_SINCE_VERSION {
            let payloads = crate::align::padded_payloads(self)?;
            let mut out = crate::align::with_payloads(self, &payloads)?.encode_body()?;
            crate::align::align_in_place(&mut out, |b| Blob::decode_body(b))?;
            out
        } else {
            self.encode_body()?
        };
        let crc = crc32(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    /// The inverse of [`decode_body`](Self::decode_body), payloads as they are.
    #[cfg(feature = "alloc")]
    fn encode_body(&self) -> Result<alloc::vec::Vec<u8>> {
        let mut out = postcard::to_allocvec(self).map_err(|_| Error::Encode)?;
        if self.version >= 2 {
            let section = postcard::to_allocvec(&(self.synthesis, self.coupling))
                .map_err(|_| Error::Encode)?;
            out.extend_from_slice(&section);
        }
        if self.version >= 3 {
            let section = postcard::to_allocvec(&self.style).map_err(|_| Error::Encode)?;
            out.extend_from_slice(&section);
        }
        if self.version >= 4 {
            let section = postcard::to_allocvec(&self.root).map_err(|_| Error::Encode)?;
            out.extend_from_slice(&section);
        }
        if self.version >= 6 {
            let section = postcard::to_allocvec(&self.start_pose).map_err(|_| Error::Encode)?;
            out.extend_from_slice(&section);
        }
        Ok(out)
    }

    /// Bytes of all weight tensors.
    pub fn weight_bytes(&self) -> usize {
        let mut n = 0usize;
        for s in &self.steps {
            n = n.saturating_add(s.inverse.byte_len() + s.inverse_bias.byte_len());
            n = n.saturating_add(s.out_w.byte_len() + s.out_b.byte_len());
            for l in &s.layers {
                n = n.saturating_add(
                    l.w_ih.byte_len() + l.w_hh.byte_len() + l.b_ih.byte_len() + l.b_hh.byte_len(),
                );
            }
        }
        n
    }
}
