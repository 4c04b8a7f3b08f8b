//! Streaming log-mel front end, matching `librosa.feature.melspectrogram` as StyleGestures
//! calls it (centred frames, periodic Hann window, power 2, Slaney mel scale and area
//! normalisation), followed by a floored natural log.
//!
//! Everything lives in a caller-provided `&mut [f32]` arena:
//!
//! | region   | f32 values        | contents                                         |
//! |----------|-------------------|--------------------------------------------------|
//! | cosines  | `n_fft/4 + 1`     | `cos(2πj/n_fft)`, `j <= n_fft/4`: the FFT's      |
//! |          |                   | twiddles and the periodic Hann window            |
//! | ring     | `n_fft + 1`       | the most recent input samples                    |
//! | work     | `n_fft`           | windowed frame, its half-size complex FFT, then  |
//! |          |                   | `|STFT|^2` of the frame in place                 |
//! | ranges   | `2 * n_mels`      | per filter: first FFT bin and bin count (as f32) |
//! | weights  | non-zero weights  | the filters' non-zero parts, filter after filter |
//! | out      | `n_mels`          | the frame handed to the sink                     |
//!
//! Frame `t` is centred on sample `t * hop`: it covers samples `t*hop - n_fft/2 ..
//! t*hop + n_fft/2`, with samples outside the signal taken from the padding. A signal of
//! `n` samples gives `1 + n / hop` frames.
//!
//! Padding edge cases: [`PadMode::Reflect`] follows numpy's `reflect`, including signals
//! shorter than the pad (the reflection repeats with period `2(n-1)`) and one-sample
//! signals (numpy repeats the sample). numpy refuses to reflect an empty signal; here an
//! empty signal is padded with zeros in both modes, so it gives one frame of
//! `ln(power_floor)`.
//!
//! All arithmetic is f32 (the target has a single-precision FPU); against librosa's
//! float64 pipeline the log-mel error stays below 1e-4 on the reference recordings.

use crate::arena::take;
use crate::{Error, Result};
use stylegestures_weights::{Features, PadMode};

/// Mel front-end parameters (see [`Features`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MelConfig {
    pub sample_rate: u32,
    /// FFT and window length; a power of two.
    pub n_fft: usize,
    /// Samples between frame centres (any positive value, also above `n_fft`).
    pub hop: usize,
    pub n_mels: usize,
    pub fmin: f32,
    pub fmax: f32,
    pub pad: PadMode,
    /// Mel power is clamped to at least this before the log.
    pub power_floor: f32,
}

/// Largest supported FFT: keeps bin indices exact when stored as f32.
const MAX_N_FFT: usize = 1 << 20;

impl MelConfig {
    pub fn from_features(f: &Features<'_>) -> Self {
        MelConfig {
            sample_rate: f.sample_rate,
            n_fft: f.n_fft as usize,
            hop: f.hop as usize,
            n_mels: f.n_mels as usize,
            fmin: f.fmin,
            fmax: f.fmax,
            pad: f.pad,
            power_floor: f.power_floor,
        }
    }

    /// Frames librosa gives for `n_samples` samples: `1 + n_samples / hop`.
    pub fn frames_for(&self, n_samples: usize) -> usize {
        match n_samples.checked_div(self.hop) {
            Some(q) => q.saturating_add(1),
            None => 0,
        }
    }

    fn validate(&self) -> Result<()> {
        if self.sample_rate == 0 {
            return Err(Error::BadConfig("mel: sample_rate must be > 0"));
        }
        if !self.n_fft.is_power_of_two() || self.n_fft < 4 || self.n_fft > MAX_N_FFT {
            return Err(Error::BadConfig(
                "mel: n_fft must be a power of two in 4..=2^20",
            ));
        }
        if self.hop == 0 {
            return Err(Error::BadConfig("mel: hop must be > 0"));
        }
        if self.n_mels == 0 || self.n_mels > u16::MAX as usize {
            return Err(Error::BadConfig("mel: n_mels must be in 1..=65535"));
        }
        if !(self.fmin.is_finite()
            && self.fmax.is_finite()
            && self.fmin >= 0.0
            && self.fmax > self.fmin)
        {
            return Err(Error::BadConfig("mel: need finite 0 <= fmin < fmax"));
        }
        if !(self.power_floor.is_normal() && self.power_floor > 0.0) {
            return Err(Error::BadConfig(
                "mel: power_floor must be a positive normal number",
            ));
        }
        // Coincident mel points would make librosa's filters NaN (0/0).
        let mel = MelPoints::new(self);
        let mut prev = mel.hz(0);
        for i in 1..self.n_mels + 2 {
            let hz = mel.hz(i);
            if hz.is_nan() || hz <= prev {
                return Err(Error::BadConfig("mel: fmin..fmax too narrow for n_mels"));
            }
            prev = hz;
        }
        Ok(())
    }

    fn n_bins(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// Centre frequency of FFT bin `k`, as `np.fft.rfftfreq(n_fft, 1/sr)` computes it.
    fn bin_hz(&self, k: usize) -> f64 {
        let d = 1.0 / self.sample_rate as f64;
        k as f64 * (1.0 / (self.n_fft as f64 * d))
    }
}

mod mel;
mod ring;

pub use mel::mel_filter_weight;
use mel::{fill_filters, for_each_filter_range, MelPoints};
use ring::{source_index, Ring};
use stylegestures_kernels::fft::{
    cos_table_len, fft, fill_cos_table, hann_window_in_place, real_power_in_place,
};

// ---------------------------------------------------------------------------------------
// Arena layout.

#[derive(Debug, Clone, Copy)]
struct Layout {
    cosines: usize,
    ring: usize,
    work: usize,
    ranges: usize,
    weights: usize,
    out: usize,
}

impl Layout {
    fn new(cfg: &MelConfig) -> Result<Self> {
        cfg.validate()?;
        let n = cfg.n_fft;
        let mut weights = 0usize;
        let mut overflow = false;
        for_each_filter_range(cfg, |_, _, len| match weights.checked_add(len) {
            Some(w) => weights = w,
            None => overflow = true,
        });
        if overflow {
            return Err(Error::SizeOverflow);
        }
        Ok(Layout {
            cosines: cos_table_len(n),
            ring: n.checked_add(1).ok_or(Error::SizeOverflow)?,
            work: n,
            ranges: cfg.n_mels.checked_mul(2).ok_or(Error::SizeOverflow)?,
            weights,
            out: cfg.n_mels,
        })
    }

    fn total(&self) -> Result<usize> {
        let parts = [
            self.cosines,
            self.ring,
            self.work,
            self.ranges,
            self.weights,
            self.out,
        ];
        parts
            .iter()
            .try_fold(0usize, |acc, &p| acc.checked_add(p))
            .ok_or(Error::SizeOverflow)
    }
}

// ---------------------------------------------------------------------------------------
// The front end.

/// Largest PCM sample magnitude the front end takes. Audio is nominally in [-1, 1); up to
/// 1e6 (int16 values passed as floats, say) a frame's total power stays within f32's range
/// (by Parseval at most (n_fft * 1e6)^2: 4.4e18 for n_fft 2048, 1.2e36 at the largest
/// n_fft), beyond it the log-mel could overflow to infinity.
pub const MAX_SAMPLE: f32 = 1e6;

/// Streaming log-mel front end over a caller-provided arena (see the module docs).
pub struct MelFrontend<'a> {
    cfg: MelConfig,
    cosines: &'a [f32],
    ranges: &'a [f32],
    weights: &'a [f32],
    ring: Ring<'a>,
    work: &'a mut [f32],
    out: &'a mut [f32],
    log_floor: f32,
    next_frame: u64,
    finished: bool,
}

impl<'a> MelFrontend<'a> {
    /// f32 values of arena [`MelFrontend::new`] needs for `cfg`; validates `cfg`.
    pub fn arena_len(cfg: &MelConfig) -> Result<usize> {
        Layout::new(cfg)?.total()
    }

    /// Lays the front end out in `arena` (at least [`MelFrontend::arena_len`] values)
    /// and precomputes the cosine table and the filters.
    pub fn new(cfg: MelConfig, arena: &'a mut [f32]) -> Result<Self> {
        let lay = Layout::new(&cfg)?;
        let needed = lay.total()?;
        if arena.len() < needed {
            return Err(Error::ArenaTooSmall {
                needed,
                got: arena.len(),
            });
        }
        let mut rest = arena;
        let cosines = take(&mut rest, lay.cosines);
        let ring = take(&mut rest, lay.ring);
        let work = take(&mut rest, lay.work);
        let ranges = take(&mut rest, lay.ranges);
        let weights = take(&mut rest, lay.weights);
        let out = take(&mut rest, lay.out);

        fill_cos_table(cosines);
        fill_filters(&cfg, ranges, weights);
        ring.fill(0.0);
        Ok(MelFrontend {
            cfg,
            cosines,
            ranges,
            weights,
            ring: Ring::new(ring),
            work,
            out,
            log_floor: libm::logf(cfg.power_floor),
            next_frame: 0,
            finished: false,
        })
    }

    pub fn config(&self) -> &MelConfig {
        &self.cfg
    }

    /// Feeds samples (f32, nominally in [-1, 1); finite and at most [`MAX_SAMPLE`] in
    /// magnitude, or an error); `sink` receives each completed frame of `n_mels` log-mel
    /// values. Output does not depend on how the input is chunked.
    pub fn push(&mut self, samples: &[f32], sink: &mut impl FnMut(&[f32])) -> Result<()> {
        if self.finished {
            return Err(Error::BadConfig(
                "mel: push after finish (call reset first)",
            ));
        }
        // One pass without early exit (it vectorises; NaN fails the comparison too), and
        // only for bad input a second to tell which error it is.
        let in_range = samples
            .iter()
            .fold(true, |ok, x| ok & (x.abs() <= MAX_SAMPLE));
        if !in_range {
            if !samples.iter().all(|x| x.is_finite()) {
                return Err(Error::NonFinite);
            }
            return Err(Error::BadConfig(
                "mel: a PCM sample exceeds 1e6 in magnitude (samples are nominally in [-1, 1))",
            ));
        }
        let mut rest = samples;
        loop {
            while self.ring.received >= self.samples_needed(self.next_frame) {
                self.emit(None, sink);
            }
            if rest.is_empty() {
                return Ok(());
            }
            // Stop at each frame's last sample so the ring still holds all of its window.
            let gap = self.samples_needed(self.next_frame) - self.ring.received;
            let n = usize::try_from(gap).unwrap_or(usize::MAX).min(rest.len());
            self.ring.extend(&rest[..n]);
            rest = &rest[n..];
        }
    }

    /// Ends the stream: pads the end and emits the remaining frames, so that `n` pushed
    /// samples give `1 + n / hop` frames in all. Later calls emit nothing.
    pub fn finish(&mut self, sink: &mut impl FnMut(&[f32])) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        let n = self.ring.received;
        let last = n / self.cfg.hop as u64;
        while self.next_frame <= last {
            self.emit(Some(n), sink);
        }
        self.finished = true;
        Ok(())
    }

    /// Forgets all input, ready for a new stream.
    pub fn reset(&mut self) {
        self.ring.reset();
        self.next_frame = 0;
        self.finished = false;
    }

    pub fn frames_emitted(&self) -> usize {
        usize::try_from(self.next_frame).unwrap_or(usize::MAX)
    }

    /// Samples that must have arrived before frame `t` can be computed without knowing
    /// where the signal ends.
    fn samples_needed(&self, t: u64) -> u64 {
        let half = (self.cfg.n_fft / 2) as u64;
        let end = t.saturating_mul(self.cfg.hop as u64).saturating_add(half);
        // Reflect-padding frame 0 mirrors samples 1..=n_fft/2, one past its window.
        match (self.cfg.pad, t) {
            (PadMode::Reflect, 0) => end + 1,
            _ => end,
        }
    }

    /// Computes frame `next_frame` and hands it to `sink`; `end` is the signal length
    /// once known (at finish), for the right-hand padding.
    fn emit(&mut self, end: Option<u64>, sink: &mut impl FnMut(&[f32])) {
        self.gather(self.next_frame, end.unwrap_or(self.ring.received));
        fft(self.work, self.cosines);
        real_power_in_place(self.work, self.cosines);
        self.apply_filters();
        sink(self.out);
        self.next_frame += 1;
    }

    /// Fills `work` with the windowed, padded frame `t` of a signal of `n` samples.
    fn gather(&mut self, t: u64, n: u64) {
        let n_fft = self.cfg.n_fft as i64;
        let first = (t.saturating_mul(self.cfg.hop as u64) as i64).saturating_sub(n_fft / 2);
        // Positions k_lo..k_hi of the frame read real samples; the rest is padding.
        let k_lo = first.saturating_neg().clamp(0, n_fft);
        let k_hi = (n as i64).saturating_sub(first).clamp(k_lo, n_fft);
        let (k_lo, k_hi) = (k_lo as usize, k_hi as usize);
        let pad = self.cfg.pad;
        let ring = &self.ring;
        let padded = |k: usize| source_index(first + k as i64, n, pad).map_or(0.0, |i| ring.get(i));
        for (k, x) in self.work[..k_lo].iter_mut().enumerate() {
            *x = padded(k);
        }
        ring.copy_to((first + k_lo as i64) as u64, &mut self.work[k_lo..k_hi]);
        for (k, x) in self.work[k_hi..].iter_mut().enumerate() {
            *x = padded(k_hi + k);
        }
        // The periodic Hann window (scipy's `get_window('hann', n, fftbins=True)`).
        hann_window_in_place(self.work, self.cosines);
    }

    /// Mel power of each band from the frame's power spectrum (in `work`), floored and logged
    /// into `out`.
    fn apply_filters(&mut self) {
        let power = &self.work[..self.cfg.n_bins().min(self.work.len())];
        let mut offset = 0;
        let mut ranges = self.ranges.chunks_exact(2);
        for outs in self.out.chunks_mut(FILTERS_AT_ONCE) {
            // Per filter of the group: its weights and the powers of its bins.
            let mut taps = [(&[][..], &[][..]); FILTERS_AT_ONCE];
            for (tap, range) in taps.iter_mut().zip(&mut ranges).take(outs.len()) {
                let (start, len) = (range[0] as usize, range[1] as usize);
                let w = self.weights.get(offset..offset + len).unwrap_or(&[]);
                *tap = (w, power.get(start..start + w.len()).unwrap_or(&[]));
                offset += len;
            }
            let mut sums = [0f32; FILTERS_AT_ONCE];
            filter_sums(&taps[..outs.len()], &mut sums);
            for (out, &mel) in outs.iter_mut().zip(&sums) {
                *out = if mel > self.cfg.power_floor {
                    libm::logf(mel)
                } else {
                    self.log_floor
                };
            }
        }
    }
}

/// Filters summed side by side by [`filter_sums`]. One on a 32-bit Arm core: an in-order
/// core gains nothing from the interleaving.
#[cfg(not(target_arch = "arm"))]
const FILTERS_AT_ONCE: usize = 4;
#[cfg(target_arch = "arm")]
const FILTERS_AT_ONCE: usize = 1;

/// `sum_t w[t] * p[t]` of each filter's (weights, powers) into `sums`, each in bin order from
/// the first bin (so the same bits as one filter after another). A group of four is summed
/// interleaved: the bins all four have as four independent chains, which a core with
/// out-of-order execution overlaps where one filter's chain alone waits on each addition
/// (the slices cut to that length, so the loop has no bounds checks); then each filter's
/// remaining bins.
#[inline]
fn filter_sums(taps: &[(&[f32], &[f32])], sums: &mut [f32]) {
    let [(w0, p0), (w1, p1), (w2, p2), (w3, p3)] = taps else {
        for ((w, p), sum) in taps.iter().zip(sums.iter_mut()) {
            *sum = w.iter().zip(*p).map(|(w, p)| w * p).sum();
        }
        return;
    };
    let common = [w0, p0, w1, p1, w2, p2, w3, p3]
        .iter()
        .map(|v| v.len())
        .min()
        .unwrap_or(0);
    let (mut s0, mut s1, mut s2, mut s3) = (0f32, 0f32, 0f32, 0f32);
    let (a0, b0, a1, b1) = (&w0[..common], &p0[..common], &w1[..common], &p1[..common]);
    let (a2, b2, a3, b3) = (&w2[..common], &p2[..common], &w3[..common], &p3[..common]);
    for t in 0..common {
        s0 += a0[t] * b0[t];
        s1 += a1[t] * b1[t];
        s2 += a2[t] * b2[t];
        s3 += a3[t] * b3[t];
    }
    for ((w, p), (sum, s)) in taps.iter().zip(sums.iter_mut().zip([s0, s1, s2, s3])) {
        *sum = s;
        for (w, p) in w[common..].iter().zip(&p[common..]) {
            *sum += w * p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::mel::filter_weight;
    use super::*;

    fn cfg(n_fft: usize, hop: usize, pad: PadMode) -> MelConfig {
        MelConfig {
            sample_rate: 16000,
            n_fft,
            hop,
            n_mels: 8,
            fmin: 0.0,
            fmax: 8000.0,
            pad,
            power_floor: 1e-10,
        }
    }

    /// Deterministic pseudo-random samples in [-1, 1).
    fn noise(n: usize, seed: u32) -> impl Iterator<Item = f32> {
        let mut s = seed.wrapping_mul(747796405).wrapping_add(2891336453);
        (0..n).map(move |_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 23) as f32 - 1.0
        })
    }

    /// Straightforward float64 reference: explicit padding, naive DFT, dense filters.
    fn reference(c: &MelConfig, x: &[f32], out: &mut [[f64; 8]; 64]) -> usize {
        let n = x.len() as u64;
        let frames = c.frames_for(x.len());
        let pts = MelPoints::new(c);
        for (t, row) in out.iter_mut().enumerate().take(frames) {
            let first = (t * c.hop) as i64 - (c.n_fft / 2) as i64;
            let mut frame = [0f64; 64];
            for (k, v) in frame[..c.n_fft].iter_mut().enumerate() {
                let w =
                    0.5 - 0.5 * libm::cos(2.0 * core::f64::consts::PI * k as f64 / c.n_fft as f64);
                let s =
                    source_index(first + k as i64, n, c.pad).map_or(0.0, |i| x[i as usize] as f64);
                *v = s * w;
            }
            for (mel, o) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                for bin in 0..c.n_bins() {
                    let (mut re, mut im) = (0.0, 0.0);
                    for (k, v) in frame[..c.n_fft].iter().enumerate() {
                        let phi = -2.0 * core::f64::consts::PI * (bin * k) as f64 / c.n_fft as f64;
                        re += v * libm::cos(phi);
                        im += v * libm::sin(phi);
                    }
                    acc += filter_weight(c, &pts, mel, bin) as f64 * (re * re + im * im);
                }
                *o = libm::log(acc.max(c.power_floor as f64));
            }
        }
        frames
    }

    fn run(c: &MelConfig, x: &[f32], chunk: usize, out: &mut [[f32; 8]; 64]) -> usize {
        let mut arena = [0f32; 1024];
        let mut fe = MelFrontend::new(*c, &mut arena).unwrap();
        let mut count = 0;
        let mut sink = |m: &[f32]| {
            out[count].copy_from_slice(m);
            count += 1;
        };
        for part in x.chunks(chunk.max(1)) {
            fe.push(part, &mut sink).unwrap();
        }
        fe.finish(&mut sink).unwrap();
        assert_eq!(fe.frames_emitted(), count);
        count
    }

    /// A front end that streamed something, then `reset`, gives a new stream the same bits
    /// as a fresh one (the fuzz target reuses one front end this way).
    #[test]
    fn reset_gives_the_frames_of_a_fresh_front_end() {
        let mut a = [0f32; 97];
        let mut b = [0f32; 61];
        for (v, r) in a.iter_mut().zip(noise(97, 3)) {
            *v = 10.0 * r;
        }
        for (v, r) in b.iter_mut().zip(noise(61, 4)) {
            *v = r;
        }
        for pad in [PadMode::Constant, PadMode::Reflect] {
            let c = cfg(16, 5, pad);
            let mut fresh = [[0f32; 8]; 64];
            let n = run(&c, &b, 7, &mut fresh);
            // The first stream stops mid-way (no finish), or is finished.
            for finish_first in [false, true] {
                let mut arena = [0f32; 1024];
                let mut fe = MelFrontend::new(c, &mut arena).unwrap();
                fe.push(&a, &mut |_| {}).unwrap();
                if finish_first {
                    fe.finish(&mut |_| {}).unwrap();
                }
                fe.reset();
                let mut again = [[0f32; 8]; 64];
                let mut count = 0;
                let mut sink = |m: &[f32]| {
                    again[count].copy_from_slice(m);
                    count += 1;
                };
                for part in b.chunks(7) {
                    fe.push(part, &mut sink).unwrap();
                }
                fe.finish(&mut sink).unwrap();
                assert_eq!(count, n, "{pad:?}");
                for (x, y) in again[..n].iter().flatten().zip(fresh[..n].iter().flatten()) {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "{pad:?}, finished first: {finish_first}"
                    );
                }
            }
        }
    }

    #[test]
    fn matches_naive_dft_for_small_configs() {
        let mut x = [0f32; 150];
        for (v, r) in x.iter_mut().zip(noise(150, 7)) {
            *v = r;
        }
        // Under miri (about 10^4 times slower) a corner of the sweep: each case checks the
        // same thing, the sweep only adds shapes.
        let (ffts, hops, lens): (&[usize], &[usize], &[usize]) = if cfg!(miri) {
            (&[4, 16], &[3, 16], &[0, 5, 40])
        } else {
            (
                &[4, 8, 16, 32, 64],
                &[1, 3, 16, 50, 70],
                &[0, 1, 2, 3, 5, 17, 40, 100, 150],
            )
        };
        // The quarter-wave cosine table needs n_fft >= 4: 2 is refused.
        let mut arena = [0f32; 64];
        assert!(MelFrontend::new(cfg(2, 1, PadMode::Constant), &mut arena).is_err());
        for pad in [PadMode::Constant, PadMode::Reflect] {
            for &n_fft in ffts {
                for &hop in hops {
                    for &len in lens {
                        let c = cfg(n_fft, hop, pad);
                        if c.frames_for(len) > 64 {
                            continue;
                        }
                        let mut want = [[0f64; 8]; 64];
                        let frames = reference(&c, &x[..len], &mut want);
                        for chunk in [1, 2, 7, 1000] {
                            let mut got = [[0f32; 8]; 64];
                            assert_eq!(run(&c, &x[..len], chunk, &mut got), frames);
                            for t in 0..frames {
                                for m in 0..8 {
                                    let d = (got[t][m] as f64 - want[t][m]).abs();
                                    assert!(
                                        d < 1e-5,
                                        "{pad:?} n_fft {n_fft} hop {hop} len {len} t {t} m {m}: {} vs {}",
                                        got[t][m],
                                        want[t][m]
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn numpy_reflect_indices() {
        // np.pad([0, 1, 2], 7, 'reflect') = [1 2 1 0 1 2 1 | 0 1 2 | 1 0 1 2 1 0 1]
        let want = [1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1, 0, 1];
        for (i, w) in want.iter().enumerate() {
            assert_eq!(source_index(i as i64 - 7, 3, PadMode::Reflect), Some(*w));
        }
        assert_eq!(source_index(-5, 1, PadMode::Reflect), Some(0));
        assert_eq!(source_index(-1, 0, PadMode::Reflect), None);
        assert_eq!(source_index(3, 3, PadMode::Constant), None);
    }

    #[test]
    fn rejects_bad_input() {
        let c = cfg(16, 4, PadMode::Constant);
        for bad in [
            MelConfig { n_fft: 12, ..c },
            MelConfig { n_fft: 0, ..c },
            MelConfig { hop: 0, ..c },
            MelConfig { n_mels: 0, ..c },
            MelConfig { fmax: 0.0, ..c },
            MelConfig {
                fmin: f32::NAN,
                ..c
            },
            MelConfig {
                power_floor: 0.0,
                ..c
            },
            MelConfig {
                sample_rate: 0,
                ..c
            },
        ] {
            assert!(
                matches!(MelFrontend::arena_len(&bad), Err(Error::BadConfig(_))),
                "{bad:?}"
            );
        }
        let need = MelFrontend::arena_len(&c).unwrap();
        let mut arena = [0f32; 256];
        assert!(matches!(
            MelFrontend::new(c, &mut arena[..need - 1]),
            Err(Error::ArenaTooSmall { .. })
        ));
        let mut fe = MelFrontend::new(c, &mut arena).unwrap();
        let mut sink = |_: &[f32]| {};
        assert_eq!(fe.push(&[0.0, f32::NAN], &mut sink), Err(Error::NonFinite));
        assert_eq!(fe.push(&[f32::INFINITY], &mut sink), Err(Error::NonFinite));
        fe.finish(&mut sink).unwrap();
        assert!(fe.push(&[0.0], &mut sink).is_err());
        fe.reset();
        fe.push(&[0.0; 9], &mut sink).unwrap();
    }

    #[test]
    fn silence_gives_log_floor() {
        let c = cfg(16, 4, PadMode::Reflect);
        let mut got = [[0f32; 8]; 64];
        let frames = run(&c, &[0.0; 10], 3, &mut got);
        assert_eq!(frames, 3);
        let floor = libm::logf(1e-10);
        assert!(got[..frames].iter().flatten().all(|&v| v == floor));
        assert_eq!(run(&c, &[], 3, &mut got), 1);
    }
}
