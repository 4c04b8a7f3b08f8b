//! The Slaney mel filterbank as librosa.filters.mel computes it (float64, cast to f32): each
//! filter's bin range and its non-zero weights.

use super::MelConfig;

pub(super) const F_SP: f64 = 200.0 / 3.0;
pub(super) const MIN_LOG_HZ: f64 = 1000.0;
pub(super) const MIN_LOG_MEL: f64 = MIN_LOG_HZ / F_SP;

pub(super) fn log_step() -> f64 {
    libm::log(6.4) / 27.0
}

pub(super) fn hz_to_mel(hz: f64) -> f64 {
    if hz >= MIN_LOG_HZ {
        MIN_LOG_MEL + libm::log(hz / MIN_LOG_HZ) / log_step()
    } else {
        hz / F_SP
    }
}

pub(super) fn mel_to_hz(mel: f64) -> f64 {
    if mel >= MIN_LOG_MEL {
        MIN_LOG_HZ * libm::exp(log_step() * (mel - MIN_LOG_MEL))
    } else {
        F_SP * mel
    }
}

/// The `n_mels + 2` band edges: `mel_to_hz(np.linspace(hz_to_mel(fmin), hz_to_mel(fmax)))`.
pub(super) struct MelPoints {
    lo: f64,
    hi: f64,
    count: usize,
}

impl MelPoints {
    pub(super) fn new(cfg: &MelConfig) -> Self {
        MelPoints {
            lo: hz_to_mel(cfg.fmin as f64),
            hi: hz_to_mel(cfg.fmax as f64),
            count: cfg.n_mels + 2,
        }
    }

    pub(super) fn hz(&self, i: usize) -> f64 {
        // np.linspace: start + i * step, with the end point set exactly.
        let mel = if i + 1 >= self.count {
            self.hi
        } else {
            i as f64 * ((self.hi - self.lo) / (self.count - 1) as f64) + self.lo
        };
        mel_to_hz(mel)
    }
}

/// librosa's filter weight (`librosa.filters.mel(..., htk=False, norm='slaney')`) of mel
/// band `mel` at FFT bin `bin`; 0 outside the filterbank. Exposed for tests.
pub fn mel_filter_weight(cfg: &MelConfig, mel: usize, bin: usize) -> f32 {
    if cfg.validate().is_err() || mel >= cfg.n_mels || bin >= cfg.n_bins() {
        return 0.0;
    }
    filter_weight(cfg, &MelPoints::new(cfg), mel, bin)
}

pub(super) fn filter_weight(cfg: &MelConfig, pts: &MelPoints, mel: usize, bin: usize) -> f32 {
    let (lo, mid, hi) = (pts.hz(mel), pts.hz(mel + 1), pts.hz(mel + 2));
    let f = cfg.bin_hz(bin);
    let lower = -(lo - f) / (mid - lo);
    let upper = (hi - f) / (hi - mid);
    // librosa stores the triangle into a float32 array, then scales it in float64.
    let tri = lower.min(upper).max(0.0) as f32;
    (tri as f64 * (2.0 / (hi - lo))) as f32
}

/// Calls `f(mel, first_bin, n_bins)` for each filter's non-zero bin range, i.e. the bins
/// strictly between the filter's outer edges. Both edges grow with `mel`, so one sweep
/// over the bins finds them all.
pub(super) fn for_each_filter_range(cfg: &MelConfig, mut f: impl FnMut(usize, usize, usize)) {
    let pts = MelPoints::new(cfg);
    let bins = cfg.n_bins();
    let (mut start, mut end) = (0usize, 0usize);
    for mel in 0..cfg.n_mels {
        let (lo, hi) = (pts.hz(mel), pts.hz(mel + 2));
        while start < bins && cfg.bin_hz(start) <= lo {
            start += 1;
        }
        while end < bins && cfg.bin_hz(end) < hi {
            end += 1;
        }
        f(mel, start, end.saturating_sub(start));
    }
}

/// Stores each filter's bin range in `ranges` and its non-zero weights in `weights`.
pub(super) fn fill_filters(cfg: &MelConfig, ranges: &mut [f32], weights: &mut [f32]) {
    let pts = MelPoints::new(cfg);
    let mut offset = 0;
    for_each_filter_range(cfg, |mel, start, len| {
        // Exact: start and len are at most 2^19 + 1 (MAX_N_FFT / 2 + 1).
        ranges[2 * mel] = start as f32;
        ranges[2 * mel + 1] = len as f32;
        for (j, w) in weights[offset..offset + len].iter_mut().enumerate() {
            *w = filter_weight(cfg, &pts, mel, start + j);
        }
        offset += len;
    });
}
