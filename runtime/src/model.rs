//! A loaded model: the validated blob view plus the sizes the synthesizer needs.

use crate::frontend::{MelConfig, MelFrontend};
use crate::Result;
use stylegestures_kernels::Kernels;
use stylegestures_weights::size::{add, mul};
use stylegestures_weights::{Blob, CellType, ModelSizes, Prior};

/// A validated, zero-copy view of a weight blob.
#[derive(Debug, Clone)]
pub struct Model<'a> {
    blob: Blob<'a>,
    sizes: ModelSizes,
    mel: MelConfig,
    layout: ArenaLayout,
    kernels: Kernels,
}

/// Lengths (in f32 values) of the synthesizer's arena regions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ArenaLayout {
    /// Per step and layer: `h` (H) and, for LSTM, `c` (H).
    pub rnn_state: usize,
    /// `[z1 | past poses L*D | control window (L+1+F)*C]`: the first RNN layer's input.
    pub input: usize,
    /// Gate pre-activations (LSTM: 4H; GRU: 3H for the input and 3H for the hidden part).
    pub gates: usize,
    /// Coupling network output, 2 * z2.
    pub coupling: usize,
    /// z, a temporary, the output pose standardised and in feature units: 4 * D.
    pub vectors: usize,
    /// One standardised control frame made from audio: C.
    pub control: usize,
    /// The int8 kernels' quantised activations (i16, two per f32): the widest matrix input.
    pub activations: usize,
    pub frontend: usize,
    pub total: usize,
}

impl ArenaLayout {
    fn new(s: &ModelSizes, mel: &MelConfig) -> Result<Self> {
        let per_layer = match s.cell {
            CellType::Lstm => mul(2, s.hidden)?,
            CellType::Gru => s.hidden,
        };
        let rnn_state = mul(mul(s.steps, s.layers)?, per_layer)?;
        let input = s.rnn_in;
        let gates = match s.cell {
            CellType::Lstm => s.gate_rows,
            CellType::Gru => mul(2, s.gate_rows)?,
        };
        let coupling = mul(2, s.z2)?;
        let vectors = mul(4, s.pose)?;
        let control = s.control;
        let widest = s.rnn_in.max(s.hidden).max(s.pose);
        let activations = add(widest, 1)? / 2;
        let frontend = MelFrontend::arena_len(mel)?;
        let mut total = 0;
        for n in [
            rnn_state,
            input,
            gates,
            coupling,
            vectors,
            control,
            activations,
            frontend,
        ] {
            total = add(total, n)?;
        }
        Ok(ArenaLayout {
            rnn_state,
            input,
            gates,
            coupling,
            vectors,
            control,
            activations,
            frontend,
            total,
        })
    }
}

impl<'a> Model<'a> {
    /// Parses and validates a blob; the model borrows `bytes`. It runs on the fastest kernel
    /// variant this CPU has ([`Kernels::best`]; detected once, here, with `std`).
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self> {
        let (blob, sizes) = Blob::from_bytes_with_sizes(bytes)?;
        let mel = MelConfig::from_features(&blob.features);
        let layout = ArenaLayout::new(&sizes, &mel)?;
        Ok(Model {
            blob,
            sizes,
            mel,
            layout,
            kernels: Kernels::best(),
        })
    }

    /// f32 values of arena a [`crate::Synthesizer`] needs.
    pub fn arena_len(&self) -> usize {
        self.layout.total
    }

    /// The kernel variant synthesis uses.
    pub fn kernels(&self) -> Kernels {
        self.kernels
    }

    /// Runs on `kernels` instead (for comparisons: [`Kernels::available`] lists them).
    pub fn set_kernels(&mut self, kernels: Kernels) {
        self.kernels = kernels;
    }

    pub fn blob(&self) -> &Blob<'a> {
        &self.blob
    }

    pub fn sizes(&self) -> &ModelSizes {
        &self.sizes
    }

    pub fn mel_config(&self) -> &MelConfig {
        &self.mel
    }

    pub(crate) fn layout(&self) -> &ArenaLayout {
        &self.layout
    }

    /// Degrees of freedom of a Student-t prior, `None` for the normal prior.
    pub fn student_df(&self) -> Option<f32> {
        match self.blob.dims.prior {
            Prior::Normal => None,
            Prior::StudentT { df } => Some(df),
        }
    }

    /// The temperature synthesis uses unless told otherwise (the blob's, 1 for a version-1
    /// blob).
    pub fn default_temperature(&self) -> f32 {
        self.blob.synthesis.temperature
    }

    /// The gesture-style channel (the control's last feature), if the model has one.
    pub fn style(&self) -> Option<stylegestures_weights::StyleChannel> {
        self.blob.style
    }

    /// Bytes of weight data read per frame.
    pub fn weight_bytes(&self) -> usize {
        self.blob.weight_bytes()
    }
}
