//! The sample history and the padding at the signal's ends (numpy's `reflect`, or zeros).

use stylegestures_weights::PadMode;

/// The last `buf.len()` samples of the stream; sample `i` (absolute index) sits at
/// `i mod buf.len()` relative to where the stream started.
pub(super) struct Ring<'a> {
    buf: &'a mut [f32],
    /// Where the next sample goes.
    write: usize,
    /// Samples pushed since the last reset.
    pub(super) received: u64,
}

impl<'a> Ring<'a> {
    /// An empty history in `buf`.
    pub(super) fn new(buf: &'a mut [f32]) -> Ring<'a> {
        Ring {
            buf,
            write: 0,
            received: 0,
        }
    }

    pub(super) fn reset(&mut self) {
        self.write = 0;
        self.received = 0;
    }

    pub(super) fn extend(&mut self, samples: &[f32]) {
        let cap = self.buf.len();
        // Only the newest `cap` samples can ever be read back.
        let skip = samples.len().saturating_sub(cap);
        self.write = (self.write + skip % cap) % cap;
        let mut rest = &samples[skip..];
        while !rest.is_empty() {
            let n = rest.len().min(cap - self.write);
            self.buf[self.write..self.write + n].copy_from_slice(&rest[..n]);
            self.write = (self.write + n) % cap;
            rest = &rest[n..];
        }
        self.received = self.received.saturating_add(samples.len() as u64);
    }

    /// Ring position of absolute sample `i`, if it is still held.
    pub(super) fn pos(&self, i: u64) -> Option<usize> {
        let cap = self.buf.len();
        let back = self.received.checked_sub(i)?;
        if back == 0 || back > cap as u64 {
            return None;
        }
        Some((self.write + cap - back as usize) % cap)
    }

    pub(super) fn get(&self, i: u64) -> f32 {
        self.pos(i).map_or(0.0, |p| self.buf[p])
    }

    /// Copies samples `first .. first + out.len()` (all held) into `out`.
    pub(super) fn copy_to(&self, first: u64, out: &mut [f32]) {
        let Some(p) = self.pos(first) else {
            out.fill(0.0);
            return;
        };
        let n = out.len().min(self.buf.len() - p);
        out[..n].copy_from_slice(&self.buf[p..p + n]);
        let m = out.len() - n;
        out[n..].copy_from_slice(&self.buf[..m]);
    }
}

/// Index of the signal sample that padded position `s` reads, for a signal of `n`
/// samples; `None` means zero.
pub(super) fn source_index(s: i64, n: u64, pad: PadMode) -> Option<u64> {
    if s >= 0 && (s as u64) < n {
        return Some(s as u64);
    }
    match (pad, n) {
        (PadMode::Constant, _) | (PadMode::Reflect, 0) => None,
        (PadMode::Reflect, 1) => Some(0),
        (PadMode::Reflect, _) => {
            // numpy's reflect is periodic with period 2(n-1) once the pad outgrows the signal.
            let period = 2 * (n as i128 - 1);
            let r = (s as i128).rem_euclid(period);
            Some(if r < n as i128 {
                r as u64
            } else {
                (period - r) as u64
            })
        }
    }
}
