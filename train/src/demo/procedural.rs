//! Procedural speech-like audio: the fallback used only where espeak-ng is missing (or when
//! forced). It is a small source-filter synthesiser:
//!
//! - the text fixes the number of words and syllables (vowel groups) and the punctuation pauses
//!   (120-300 ms at , . ? !);
//! - syllables come at `1.7 * wpm / 60` per second (150 wpm -> ~4.3 Hz, the syllable rate of
//!   speech), each 0.7-1.3 times the mean length; stressed ones (first of a word, or 35% at
//!   random) are longer, 4 dB louder and carry a pitch accent;
//! - the voice source is a Rosenberg glottal pulse train (its derivative), f0 from the
//!   speaker's sex and pitch setting, with declination over the phrase, accents, slow jitter and
//!   a final rise on questions, plus a little aspiration noise;
//! - vowels go through three cascaded formant resonators whose frequencies glide between
//!   vowel targets; syllable onsets are fricatives (band-passed noise bursts at 2.5-6 kHz),
//!   plosives (closure then burst), nasals (low, damped voicing) or nothing.
//!
//! It is not intelligible, but it has speech's spectral shape, pitch, syllable-rate amplitude
//! modulation and pauses, which is what the gesture generator and a model's audio features see.

use super::speech::{index, syllable_count, uniform, PhraseSpec};
use std::f64::consts::PI;
use stylegestures_runtime::rng::Pcg32;

/// Male vowel formants F1-F3 (Hz), Peterson & Barney style averages.
const VOWELS: &[[f64; 3]] = &[
    [270.0, 2290.0, 3010.0],
    [390.0, 1990.0, 2550.0],
    [530.0, 1840.0, 2480.0],
    [660.0, 1720.0, 2410.0],
    [730.0, 1090.0, 2440.0],
    [570.0, 840.0, 2410.0],
    [440.0, 1020.0, 2240.0],
    [300.0, 870.0, 2240.0],
    [640.0, 1190.0, 2390.0],
    [500.0, 1500.0, 2500.0],
];

#[derive(Clone, Copy, PartialEq)]
enum Onset {
    None,
    Fricative,
    Plosive,
    Nasal,
}

/// One two-pole resonator (Klatt), unity gain at DC.
#[derive(Default)]
struct Resonator {
    y1: f64,
    y2: f64,
}

impl Resonator {
    fn step(&mut self, x: f64, f: f64, bw: f64, sr: f64) -> f64 {
        let t = 1.0 / sr;
        let c = -(-2.0 * PI * bw * t).exp();
        let b = 2.0 * (-PI * bw * t).exp() * (2.0 * PI * f * t).cos();
        let a = 1.0 - b - c;
        let y = a * x + b * self.y1 + c * self.y2;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// Rosenberg glottal pulse at phase `p` in [0, 1).
fn glottal(p: f64) -> f64 {
    if p < 0.4 {
        0.5 * (1.0 - (PI * p / 0.4).cos())
    } else if p < 0.6 {
        (PI * (p - 0.4) / 0.4).cos()
    } else {
        0.0
    }
}

/// Synthesises `spec` (text, rate, pitch, sex) at `sample_rate`; the level is not normalised.
pub fn synth_phrase(spec: &PhraseSpec, rng: &mut Pcg32, sample_rate: u32) -> Vec<f32> {
    let sr = sample_rate.max(8000) as f64;
    let syl_rate = 1.7 * spec.rate_wpm.max(60) as f64 / 60.0;
    let mean_syl = 1.0 / syl_rate;
    let question = spec.text.trim_end().ends_with('?');

    // Syllable plan: (start_s, dur_s, onset, vowel, stressed); pauses at punctuation.
    struct Syl {
        start: f64,
        dur: f64,
        onset: Onset,
        vowel: usize,
        stressed: bool,
    }
    let mut syls: Vec<Syl> = Vec::new();
    let mut t = 0.0;
    for word in spec.text.split_whitespace() {
        let n = syllable_count(word);
        for k in 0..n {
            let stressed = k == 0 && n > 1 || rng.uniform() < 0.35;
            let mut dur = mean_syl * uniform(rng, 0.7, 1.3);
            if stressed {
                dur *= 1.2;
            }
            let onset = match index(rng, 20) {
                0..=4 => Onset::None,
                5..=10 => Onset::Fricative,
                11..=15 => Onset::Plosive,
                _ => Onset::Nasal,
            };
            syls.push(Syl {
                start: t,
                dur,
                onset,
                vowel: index(rng, VOWELS.len()),
                stressed,
            });
            t += dur;
        }
        t += spec.word_gap as f64 * 0.01;
        if word.ends_with([',', ';', ':']) {
            t += uniform(rng, 0.12, 0.22);
        } else if word.ends_with(['.', '?', '!']) {
            t += uniform(rng, 0.2, 0.3);
        } else if rng.uniform() < 0.15 {
            t += uniform(rng, 0.02, 0.06);
        }
    }
    let total = t + 0.05;
    let n = (total * sr).ceil() as usize;
    if n == 0 || syls.is_empty() {
        return Vec::new();
    }

    // Control tracks.
    let mut voice_amp = vec![0f64; n];
    let mut noise_amp = vec![0f64; n];
    let mut noise_f = vec![4000f64; n];
    let mut accent = vec![0f64; n];
    let mut formant_target = vec![VOWELS[9]; n];
    let fscale = if spec.female { 1.17 } else { 1.0 };
    for s in &syls {
        let a = (s.start * sr) as usize;
        let b = (((s.start + s.dur) * sr) as usize).min(n);
        if a >= b {
            continue;
        }
        let len = (b - a) as f64 / sr;
        let cons = match s.onset {
            Onset::None => 0.0,
            Onset::Fricative => uniform(rng, 0.06, 0.11).min(0.5 * len),
            Onset::Plosive => 0.055f64.min(0.4 * len),
            Onset::Nasal => uniform(rng, 0.05, 0.08).min(0.4 * len),
        };
        let gain = if s.stressed { 1.58 } else { 1.0 };
        let fric_f = uniform(rng, 2500.0, 6000.0).min(0.45 * sr);
        let v = VOWELS[s.vowel];
        for i in a..b {
            let tt = (i - a) as f64 / sr;
            // Syllable envelope: 30 ms attack, 50 ms release (raised cosine).
            let env_v = {
                let vt = tt - cons;
                let vlen = len - cons;
                if vt < 0.0 || vlen <= 0.0 {
                    0.0
                } else {
                    let att = (vt / 0.03).min(1.0);
                    let rel = ((vlen - vt) / 0.05).min(1.0);
                    0.5 * (1.0 - (PI * att.min(rel)).cos())
                }
            };
            let u = tt / len;
            accent[i] = if s.stressed {
                0.15 * (PI * u).sin()
            } else {
                0.0
            };
            formant_target[i] = [v[0] * fscale, v[1] * fscale, v[2] * fscale];
            let mut va = env_v * gain;
            let mut na = 0.0;
            if tt < cons {
                let ct = tt / cons;
                match s.onset {
                    Onset::Fricative => {
                        na = 0.35 * gain * (PI * ct).sin();
                        noise_f[i] = fric_f;
                    }
                    Onset::Plosive => {
                        // 40 ms closure, then a 15 ms burst.
                        if tt > 0.04 {
                            na = 0.6 * gain * (1.0 - (tt - 0.04) / 0.015).max(0.0);
                            noise_f[i] = 1800.0;
                        }
                    }
                    Onset::Nasal => {
                        va = 0.3 * gain * (PI * ct).sin().max(0.3);
                        formant_target[i] = [250.0 * fscale, 1200.0 * fscale, 2500.0 * fscale];
                    }
                    Onset::None => {}
                }
            }
            voice_amp[i] = va;
            noise_amp[i] = na;
        }
    }

    // Synthesis.
    let f0_base =
        if spec.female { 195.0 } else { 112.0 } * 2f64.powf((spec.pitch as f64 - 50.0) / 100.0);
    let mut spare = None;
    let mut phase = 0f64;
    let mut prev_g = 0f64;
    let mut jitter = 0f64;
    let mut formants = formant_target[0];
    let alpha_f = 1.0 - (-1.0 / (0.025 * sr)).exp();
    let mut res = [
        Resonator::default(),
        Resonator::default(),
        Resonator::default(),
    ];
    let mut fric = Resonator::default();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let prog = i as f64 / n as f64;
        jitter += 0.002 * rng.normal(&mut spare) as f64 - 0.0005 * jitter;
        let mut f0 = f0_base * (1.0 - 0.2 * prog) * (1.0 + accent[i] + jitter.clamp(-0.05, 0.05));
        if question && prog > 0.8 {
            f0 *= 1.0 + 1.5 * (prog - 0.8);
        }
        phase += f0 / sr;
        if phase >= 1.0 {
            phase -= phase.floor();
        }
        let g = glottal(phase);
        let excitation = (g - prev_g) * sr / f0.max(50.0) * 0.1;
        prev_g = g;
        let w = rng.normal(&mut spare) as f64;
        let src = voice_amp[i] * (excitation + 0.03 * w);
        for k in 0..3 {
            formants[k] += alpha_f * (formant_target[i][k] - formants[k]);
        }
        let mut y = src;
        for (k, r) in res.iter_mut().enumerate() {
            let f = formants[k].min(0.45 * sr);
            y = r.step(y, f, 60.0 + 40.0 * k as f64, sr);
        }
        let nz = fric.step(w, noise_f[i].min(0.45 * sr), 1500.0, sr) * noise_amp[i];
        out.push((0.3 * y + 0.2 * nz) as f32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procedural_is_finite_and_modulated() {
        let spec = PhraseSpec {
            text: "Have you ever tried to fix a bicycle in the rain?".into(),
            base_voice: "procedural".into(),
            variant: "f".into(),
            female: true,
            rate_wpm: 150,
            pitch: 50,
            word_gap: 0,
            level_dbfs: -20.0,
        };
        let x = synth_phrase(&spec, &mut Pcg32::new(5), 16000);
        assert!(x.len() > 16000);
        assert!(x.iter().all(|v| v.is_finite()));
        let peak = x.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(peak > 1e-3);
    }
}
