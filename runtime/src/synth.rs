//! The streaming synthesizer: control frames (or PCM) in, one pose per control frame out.

use crate::arena::take;
use crate::flow::{reverse_step, StepScratch};
use crate::frontend::MelFrontend;
use crate::linear::{vector_at, Linear};
use crate::rng::{sample_latent, Pcg32};
use crate::{Error, Model, Result};
use stylegestures_weights::ModelSizes;

/// A pose that became ready.
#[derive(Debug, Clone, Copy)]
pub struct PoseFrame<'p> {
    /// Output frame number, from 0.
    pub index: u64,
    /// The pose as the flow produced it (standardised features).
    pub standardised: &'p [f32],
    /// The pose in feature units (exponential maps, radians): `standardised * std + mean`.
    pub features: &'p [f32],
    /// False for the first L frames, which are the model's start pose by construction (its
    /// data's rest pose, or the mean pose where the blob records none).
    pub generated: bool,
}

/// Frames of recurrent warm-up before the first generated frame of a model with a start pose
/// (see `Core::warm_up`; a one-time cost of 5 frames' compute).
pub const WARM_UP_FRAMES: usize = 5;

/// The synthesis state apart from the audio front end (so both can be borrowed at once).
struct Core<'m, 'a> {
    model: &'m Model<'m>,
    sizes: ModelSizes,
    rnn_state: &'a mut [f32],
    /// `[z1 | past poses | control window]`
    input: &'a mut [f32],
    gates: &'a mut [f32],
    coupling: &'a mut [f32],
    z: &'a mut [f32],
    tmp: &'a mut [f32],
    pose: &'a mut [f32],
    features: &'a mut [f32],
    control: &'a mut [f32],
    /// The int8 kernels' activation scratch.
    activations: &'a mut [i16],
    rng: Pcg32,
    seed: u64,
    temperature: f32,
    /// The style channel's value, standardised (0, the training mean, until set).
    style: f32,
    controls_in: u64,
    poses_out: u64,
}

impl<'m, 'a> Core<'m, 'a> {
    fn reset(&mut self) {
        self.rnn_state.iter_mut().for_each(|v| *v = 0.0);
        self.input.iter_mut().for_each(|v| *v = 0.0);
        // Every past-pose slot holds the start pose: a history at rest, as the training
        // data's own starts and pauses are (the mean pose, zeros, is rarely a pose the data
        // holds, and the first frames moved away from it).
        let s = self.sizes;
        self.start_pose_into_pose();
        for slot in self.input[s.z1..s.z1 + s.seqlen * s.pose].chunks_exact_mut(s.pose) {
            slot.copy_from_slice(self.pose);
        }
        self.rng = Pcg32::new(self.seed);
        self.controls_in = 0;
        self.poses_out = 0;
    }

    /// Whether the next control frame completes a frame that the flow generates.
    fn next_is_generated(&self) -> bool {
        let s = &self.sizes;
        self.controls_in >= (s.lookahead + s.seqlen) as u64
    }

    fn push_frame(
        &mut self,
        frame: &[f32],
        latent: Option<&[f32]>,
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        let s = self.sizes;
        if frame.len() != s.control {
            return Err(Error::WrongLength {
                expected: s.control,
                got: frame.len(),
            });
        }
        if !frame.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite);
        }
        if let Some(l) = latent {
            if l.len() != s.pose {
                return Err(Error::WrongLength {
                    expected: s.pose,
                    got: l.len(),
                });
            }
            if !l.iter().all(|v| v.is_finite()) {
                return Err(Error::NonFinite);
            }
        }
        let generated = self.next_is_generated();
        // Shift the control window left by one frame and append the new one.
        let controls = &mut self.input[s.z1 + s.seqlen * s.pose..];
        controls.copy_within(s.control.., 0);
        let last = controls.len() - s.control;
        controls[last..].copy_from_slice(frame);
        self.controls_in += 1;
        if self.controls_in <= s.lookahead as u64 {
            return Ok(());
        }
        if generated {
            if self.poses_out == s.seqlen as u64 && self.model.blob().start_pose.is_some() {
                self.warm_up()?;
            }
            match latent {
                Some(l) => self.z.copy_from_slice(l),
                None => sample_latent(
                    &mut self.rng,
                    self.model.student_df(),
                    self.temperature,
                    self.z,
                ),
            }
            self.reverse_flow()?;
            if !self.z.iter().all(|v| v.is_finite()) {
                // Weights whose products overflow f32 (a blob can hold any finite values).
                return Err(Error::NonFiniteOutput);
            }
            self.pose.copy_from_slice(self.z);
            // The new pose enters the autoregressive window.
            let past = &mut self.input[s.z1..s.z1 + s.seqlen * s.pose];
            past.copy_within(s.pose.., 0);
            let last = past.len() - s.pose;
            past[last..].copy_from_slice(self.z);
        } else {
            self.start_pose_into_pose();
        }
        let sc = &self.model.blob().scalers;
        for (i, (f, p)) in self.features.iter_mut().zip(self.pose.iter()).enumerate() {
            *f = p * vector_at(&sc.pose_std, i) + vector_at(&sc.pose_mean, i);
        }
        sink(PoseFrame {
            index: self.poses_out,
            standardised: self.pose,
            features: self.features,
            generated,
        });
        self.poses_out += 1;
        Ok(())
    }

    /// Runs the recurrent networks [`WARM_UP_FRAMES`] times on the first frame's input (the
    /// start pose as every past pose, the first control window) at the mode, the outputs
    /// discarded and no latent drawn, so that the first sampled frame comes from a state as
    /// after a resting history rather than from zeros. On the bundled model, from zero states
    /// the first sampled frame jumped by a gesture's worth (29 deg summed over the 18 arm
    /// channels, against 1-3 deg per frame in the data's pauses); after 5, 10 or 20 warm-up
    /// frames by 3 deg alike.
    fn warm_up(&mut self) -> Result<()> {
        for _ in 0..WARM_UP_FRAMES {
            self.z.iter_mut().for_each(|v| *v = 0.0);
            self.reverse_flow()?;
        }
        Ok(())
    }

    /// `pose` := the blob's start pose (validated to be `[D]` f32), zeros without one.
    fn start_pose_into_pose(&mut self) {
        let start = self.model.blob().start_pose.as_ref();
        for (i, p) in self.pose.iter_mut().enumerate() {
            *p = start.map_or(0.0, |t| vector_at(t, i));
        }
    }

    fn reverse_flow(&mut self) -> Result<()> {
        let s = self.sizes;
        let per_step = self.rnn_state.len() / s.steps;
        let mut scratch = StepScratch {
            input: self.input,
            gates: self.gates,
            coupling: self.coupling,
            tmp: self.tmp,
            linear: Linear {
                kernels: self.model.kernels(),
                scratch: self.activations,
            },
        };
        let coupling = self.model.blob().coupling;
        for (k, step) in self.model.blob().steps.iter().enumerate().rev() {
            let state = &mut self.rnn_state[k * per_step..(k + 1) * per_step];
            reverse_step(step, coupling, &s, self.z, state, &mut scratch)?;
        }
        Ok(())
    }
}

/// Frame-by-frame synthesis over a caller-provided arena; nothing allocates.
///
/// Feed either standardised control frames ([`push_control`](Self::push_control)) or PCM
/// audio at the model's sample rate ([`push_pcm`](Self::push_pcm)), then call
/// [`finish`](Self::finish): the output has exactly one pose per control frame, the first L
/// of them the model's start pose (see [`PoseFrame::generated`]).
pub struct Synthesizer<'m, 'a> {
    core: Core<'m, 'a>,
    frontend: MelFrontend<'a>,
    stream: Stream,
}

/// Where a synthesizer is in its life: a stream takes either control frames or PCM, ends
/// with [`Synthesizer::finish`], and after that (or after an error) takes nothing until
/// [`Synthesizer::reset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    /// Nothing pushed since the last reset.
    Fresh,
    Control,
    Pcm,
    Finished,
    /// A push or finish failed part-way: the recurrent state is not to be trusted.
    Failed,
}

impl<'m, 'a> Synthesizer<'m, 'a> {
    /// Lays the synthesizer out in `arena` (at least [`Model::arena_len`] values).
    pub fn new(model: &'m Model<'m>, arena: &'a mut [f32], seed: u64) -> Result<Self> {
        let lay = *model.layout();
        if arena.len() < lay.total {
            return Err(Error::ArenaTooSmall {
                needed: lay.total,
                got: arena.len(),
            });
        }
        let sizes = *model.sizes();
        let mut rest: &'a mut [f32] = arena;
        let rnn_state = take(&mut rest, lay.rnn_state);
        let input = take(&mut rest, lay.input);
        let gates = take(&mut rest, lay.gates);
        let coupling = take(&mut rest, lay.coupling);
        let vectors = take(&mut rest, lay.vectors);
        let control = take(&mut rest, lay.control);
        // f32 to i16 always fits (alignment 4 >= 2, size 4 = 2 x 2); still no panic path.
        let activations = bytemuck::try_cast_slice_mut(take(&mut rest, lay.activations))
            .map_err(|_| Error::BadConfig("arena cannot hold the activation scratch"))?;
        let fe = take(&mut rest, lay.frontend);
        let (z, vectors) = vectors.split_at_mut(sizes.pose);
        let (tmp, vectors) = vectors.split_at_mut(sizes.pose);
        let (pose, features) = vectors.split_at_mut(sizes.pose);
        let frontend = MelFrontend::new(*model.mel_config(), fe)?;
        let mut core = Core {
            model,
            sizes,
            rnn_state,
            input,
            gates,
            coupling,
            z,
            tmp,
            pose,
            features,
            control,
            activations,
            rng: Pcg32::new(seed),
            seed,
            temperature: model.default_temperature(),
            style: 0.0,
            controls_in: 0,
            poses_out: 0,
        };
        core.reset();
        Ok(Synthesizer {
            core,
            frontend,
            stream: Stream::Fresh,
        })
    }

    /// Sampling temperature (standard deviation of the latent; default: the model's,
    /// [`Model::default_temperature`]).
    pub fn set_temperature(&mut self, t: f32) -> Result<()> {
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::BadConfig("temperature must be finite and >= 0"));
        }
        self.core.temperature = t;
        Ok(())
    }

    /// The sampling temperature in use.
    pub fn temperature(&self) -> f32 {
        self.core.temperature
    }

    /// Sets the gesture style of a model with a style channel ([`Model::style`]), in the
    /// feature's own units (for example hand height in BVH units), for every frame made from
    /// PCM from now on; until set, the training mean. Kept across [`reset`](Self::reset).
    pub fn set_style(&mut self, value: f32) -> Result<()> {
        let i = self.style_index()?;
        if !value.is_finite() {
            return Err(Error::NonFinite);
        }
        let sc = &self.core.model.blob().scalers;
        let s = (value - vector_at(&sc.control_mean, i)) / vector_at(&sc.control_std, i);
        if !s.is_finite() {
            return Err(Error::NonFinite);
        }
        self.core.style = s;
        Ok(())
    }

    /// [`set_style`](Self::set_style) at quantile `q` (0 to 1) of the training values,
    /// interpolated linearly between the 5% steps the blob records.
    pub fn set_style_quantile(&mut self, q: f32) -> Result<()> {
        let Some(style) = self.core.model.style() else {
            return Err(Error::BadConfig("the model has no style channel"));
        };
        if style.quantiles.is_none() {
            return Err(Error::BadConfig(
                "the model records no style quantiles: give a style value",
            ));
        }
        match style.value_at_quantile(q) {
            Some(v) => self.set_style(v),
            None => Err(Error::BadConfig("a style quantile must be in 0..=1")),
        }
    }

    /// Where the style value goes in a control frame, if the model has a style channel.
    fn style_index(&self) -> Result<usize> {
        if self.core.model.style().is_none() {
            return Err(Error::BadConfig("the model has no style channel"));
        }
        Ok(self.core.model.mel_config().n_mels)
    }

    /// Starts over: zero RNN states and control window, the past poses at the start pose, the
    /// PRNG re-seeded with the same seed.
    pub fn reset(&mut self) {
        self.core.reset();
        self.frontend.reset();
        self.stream = Stream::Fresh;
    }

    /// Enters (or continues) a stream of `kind`, refusing what the stream's state does not
    /// allow.
    fn enter(&mut self, kind: Stream) -> Result<()> {
        match self.stream {
            Stream::Fresh => {
                self.stream = kind;
                Ok(())
            }
            s if s == kind => Ok(()),
            Stream::Finished => Err(Error::BadConfig("push after finish: call reset first")),
            Stream::Failed => Err(Error::BadConfig(
                "push after a failed push or finish: call reset first",
            )),
            _ => Err(Error::BadConfig(
                "a stream takes control frames or PCM, not both: call reset to switch",
            )),
        }
    }

    /// The outcome of pushing one control frame: input refused as a whole (wrong length, not
    /// finite) leaves the stream as it was; any other error happened part-way.
    fn settle(&mut self, r: Result<()>) -> Result<()> {
        if let Err(e) = r {
            if !matches!(e, Error::WrongLength { .. } | Error::NonFinite) {
                self.stream = Stream::Failed;
            }
        }
        r
    }

    /// Control frames received so far.
    pub fn controls_received(&self) -> u64 {
        self.core.controls_in
    }

    /// True when the next pushed control frame makes the flow generate a pose (and so
    /// consumes a latent).
    pub fn next_consumes_latent(&self) -> bool {
        self.core.next_is_generated()
    }

    /// Pushes one standardised control frame (C values); `sink` gets the pose that became ready.
    pub fn push_control(
        &mut self,
        frame: &[f32],
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        self.enter(Stream::Control)?;
        let r = self.core.push_frame(frame, None, sink);
        self.settle(r)
    }

    /// As [`push_control`](Self::push_control), with the latent for the generated frame
    /// given (D values; ignored when this push generates nothing).
    pub fn push_control_with_latent(
        &mut self,
        frame: &[f32],
        latent: &[f32],
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        self.enter(Stream::Control)?;
        let r = self.core.push_frame(frame, Some(latent), sink);
        self.settle(r)
    }

    /// Pushes mono PCM samples in [-1, 1) at the model's sample rate.
    pub fn push_pcm(
        &mut self,
        samples: &[f32],
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        self.check_audio_model()?;
        self.enter(Stream::Pcm)?;
        let core = &mut self.core;
        let mut failed = None;
        // The front end checks all samples before it takes any: its errors refuse the
        // input as a whole; a failure of the flow happens part-way.
        self.frontend.push(samples, &mut |mel| {
            if failed.is_none() {
                failed = Self::push_mel(core, mel, sink).err();
            }
        })?;
        match failed {
            Some(e) => {
                self.stream = Stream::Failed;
                Err(e)
            }
            None => Ok(()),
        }
    }

    /// Ends the input: drains the audio front end (if PCM was pushed) and pads with F
    /// frames of silence, so every input frame has its pose. Calling it again does nothing;
    /// pushing after it is an error until [`reset`](Self::reset).
    pub fn finish(&mut self, sink: &mut impl FnMut(PoseFrame<'_>)) -> Result<()> {
        match self.stream {
            Stream::Finished => return Ok(()),
            Stream::Failed => {
                return Err(Error::BadConfig(
                    "finish after a failed push: call reset first",
                ))
            }
            _ => {}
        }
        let r = self.drain_and_pad(sink);
        self.stream = if r.is_ok() {
            Stream::Finished
        } else {
            Stream::Failed
        };
        r
    }

    fn drain_and_pad(&mut self, sink: &mut impl FnMut(PoseFrame<'_>)) -> Result<()> {
        if self.stream == Stream::Pcm {
            let core = &mut self.core;
            let mut failed = None;
            self.frontend.finish(&mut |mel| {
                if failed.is_none() {
                    failed = Self::push_mel(core, mel, sink).err();
                }
            })?;
            if let Some(e) = failed {
                return Err(e);
            }
        }
        let silence = self.core.model.blob().scalers.silence;
        for _ in 0..self.core.sizes.lookahead {
            for (i, c) in self.core.control.iter_mut().enumerate() {
                *c = vector_at(&silence, i);
            }
            // Silence padding keeps the style: it is what the speaker is, not what is said.
            let n_mels = self.core.model.mel_config().n_mels;
            Self::put_style(&mut self.core, n_mels);
            Self::push_own_control(&mut self.core, sink)?;
        }
        Ok(())
    }

    /// Pushes the frame in the arena's `control` region (moved out for the call, since
    /// `push_frame` borrows the rest of `core` mutably).
    fn push_own_control(
        core: &mut Core<'m, 'a>,
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        let control = core::mem::take(&mut core.control);
        let r = core.push_frame(control, None, sink);
        core.control = control;
        r
    }

    fn check_audio_model(&self) -> Result<()> {
        let style = usize::from(self.core.model.style().is_some());
        if self.core.model.mel_config().n_mels + style != self.core.sizes.control {
            return Err(Error::BadConfig(
                "model has extra control features; push control frames",
            ));
        }
        Ok(())
    }

    /// Standardises one log-mel frame and pushes it.
    fn push_mel(
        core: &mut Core<'m, 'a>,
        mel: &[f32],
        sink: &mut impl FnMut(PoseFrame<'_>),
    ) -> Result<()> {
        let sc = &core.model.blob().scalers;
        for (i, (c, m)) in core.control.iter_mut().zip(mel).enumerate() {
            *c = (m - vector_at(&sc.control_mean, i)) / vector_at(&sc.control_std, i);
        }
        Self::put_style(core, mel.len());
        Self::push_own_control(core, sink)
    }

    /// Writes the style value after the `n_mels` bands of the control frame (if the model
    /// has a style channel, the frame's last value).
    fn put_style(core: &mut Core<'m, 'a>, n_mels: usize) {
        if core.model.style().is_some() {
            if let Some(c) = core.control.get_mut(n_mels) {
                *c = core.style;
            }
        }
    }
}
