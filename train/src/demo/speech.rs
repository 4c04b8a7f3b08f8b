//! The synthetic speaker's words and voices: a built-in list of English sentences, random
//! phrase plans (text, voice, rate, pitch, level) and the espeak-ng front end.
//!
//! espeak-ng is run as a subprocess (no shell): `espeak-ng -v VOICE -s RATE -p PITCH -g GAP
//! -w FILE TEXT`, which writes a 22050 Hz 16-bit mono WAV. Its output is deterministic for a
//! given espeak-ng version, so the demo data are reproducible bit for bit.

use anyhow::{anyhow, bail, Context, Result};
use std::path::Path;
use std::process::{Command, Stdio};
use stylegestures_runtime::rng::Pcg32;

/// The espeak-ng binary looked up on `PATH`.
pub const ESPEAK_BIN: &str = "espeak-ng";

/// Sentences the synthetic speaker says (written for this project). Varied lengths,
/// statements, questions, exclamations, numbers and lists, so prosody varies too.
pub const SENTENCES: &[&str] = &[
    "Good morning, everyone.",
    "Let me tell you what happened yesterday.",
    "I honestly did not expect that at all!",
    "Have you ever tried to fix a bicycle in the rain?",
    "The train was forty minutes late, again.",
    "So we packed everything into the car and drove north.",
    "Wait, what did you just say?",
    "That is the best idea I have heard all week.",
    "There were about three hundred people in the hall.",
    "No, no, no, that is not how it works.",
    "First you mix the flour, then you add the eggs, and then you wait.",
    "Why would anyone build a house on a hill like that?",
    "It costs twelve dollars and fifty cents.",
    "Honestly, I think we should start over.",
    "She said the meeting moved to half past four.",
    "Look at this!",
    "The river was wide, slow and very cold.",
    "Do you remember the name of that little restaurant?",
    "We counted the birds: one, two, three, four, five.",
    "My grandfather grew up on a small farm by the sea.",
    "Absolutely not!",
    "The numbers went up by seventeen percent last year.",
    "If it rains tomorrow, we will stay inside and play cards.",
    "Could you pass me the salt, please?",
    "I have been thinking about this for a long time.",
    "The best part was the view from the top.",
    "And then, out of nowhere, the lights went out.",
    "Is that really what you want?",
    "Nobody knows exactly how old the bridge is.",
    "We need more time, more people, and a bigger budget.",
    "On the second of March, the whole town came together.",
    "You would not believe how loud it was!",
    "Turn left at the church and keep going for two miles.",
    "What do you think?",
    "The cat sat on the windowsill and watched the snow.",
    "In nineteen ninety eight, everything changed.",
    "Well, that depends on who you ask.",
    "It took us six hours to climb that mountain.",
    "Seriously, stop laughing, this is important.",
    "Where did you put the keys?",
    "The coffee here is surprisingly good.",
    "I will say it once more, slowly, so everyone can follow.",
    "There is a big difference between knowing and understanding.",
    "Ten, nine, eight, seven, and lift off!",
    "How many languages do you speak?",
    "The museum opens at nine and closes at five.",
    "Oh, I love that song!",
    "They walked along the beach until the sun went down.",
    "You have to be patient with these things.",
    "Can we talk about something else for a minute?",
    "The report has two hundred and forty pages.",
    "Right, let us get started.",
    "It was cold, it was dark, and we were completely lost.",
    "Who left the door open?",
    "My sister plays the violin in a small orchestra.",
    "That was incredible!",
    "Every Sunday we had pancakes for breakfast.",
    "Think about it for a second.",
    "The package arrived three days early.",
    "Why is the sky blue, and why are sunsets red?",
    "Please keep your voice down, the baby is sleeping.",
    "We won the game by a single point!",
    "The recipe needs half a cup of sugar and a pinch of salt.",
    "I am not sure, but I think it was on Tuesday.",
    "Hold on, let me check my notes.",
    "Imagine a city without any cars.",
    "The old clock in the hall strikes every hour.",
    "What a beautiful day!",
    "Scientists measured the temperature every fifteen minutes.",
    "To be fair, nobody really prepared for this.",
    "Okay, so here is the plan.",
    "You can either wait here or come with us.",
];

/// espeak-ng base voices tried (English accents). Voices that do not work on this machine are
/// dropped at start-up ([`probe_voices`]).
pub const BASE_VOICES: &[&str] = &[
    "en-us",
    "en-gb",
    "en-gb-scotland",
    "en-gb-x-rp",
    "en-029",
    "en-us-nyc",
    "en-gb-x-gbclan",
    "en-gb-x-gbcwmd",
];

/// espeak-ng voice variants (appended as `+NAME`) and whether each sounds female.
pub const VARIANTS: &[(&str, bool)] = &[
    ("m1", false),
    ("m2", false),
    ("m3", false),
    ("m4", false),
    ("m5", false),
    ("m6", false),
    ("m7", false),
    ("f1", true),
    ("f2", true),
    ("f3", true),
    ("f4", true),
    ("f5", true),
    ("klatt", false),
    ("klatt2", false),
    ("klatt3", false),
];

/// One phrase (breath group) the speaker says.
#[derive(Clone, Debug, PartialEq)]
pub struct PhraseSpec {
    pub text: String,
    /// Base voice, e.g. "en-gb" (for the procedural fallback: "procedural").
    pub base_voice: String,
    /// Variant, e.g. "f3".
    pub variant: String,
    pub female: bool,
    /// Words per minute (120-200).
    pub rate_wpm: u32,
    /// espeak-ng pitch (30-70).
    pub pitch: u32,
    /// Extra gap between words, units of 10 ms (espeak-ng `-g`).
    pub word_gap: u32,
    /// Target RMS level of the phrase's voiced part, dBFS.
    pub level_dbfs: f64,
}

impl PhraseSpec {
    /// The espeak-ng voice argument, e.g. "en-gb+f3".
    pub fn voice(&self) -> String {
        format!("{}+{}", self.base_voice, self.variant)
    }
}

/// Uniform float in [lo, hi).
pub(crate) fn uniform(rng: &mut Pcg32, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform() as f64
}

/// Uniform index in 0..n (0 when n == 0).
pub(crate) fn index(rng: &mut Pcg32, n: usize) -> usize {
    if n == 0 {
        return 0;
    }
    ((rng.next_u32() as u64 * n as u64) >> 32) as usize
}

/// A random phrase: one sentence (70%) or two (30%), a random voice from `voices`
/// (`(base, variant, female)`), rate 120-200 wpm, pitch 30-70, level around -22 dBFS.
pub fn random_phrase(rng: &mut Pcg32, voices: &[(String, String, bool)]) -> PhraseSpec {
    let n = if rng.uniform() < 0.3 { 2 } else { 1 };
    let mut text = String::new();
    for k in 0..n {
        if k > 0 {
            text.push(' ');
        }
        text.push_str(SENTENCES[index(rng, SENTENCES.len())]);
    }
    let (base_voice, variant, female) = match voices.get(index(rng, voices.len())) {
        Some(v) => v.clone(),
        None => ("procedural".to_string(), "m".to_string(), false),
    };
    let rate_wpm = 120 + index(rng, 81) as u32;
    let pitch = 30 + index(rng, 41) as u32;
    let word_gap = if rng.uniform() < 0.25 {
        1 + index(rng, 3) as u32
    } else {
        0
    };
    let mut spare = None;
    let level_dbfs = (-22.0 + 4.0 * rng.normal(&mut spare) as f64).clamp(-32.0, -14.0);
    PhraseSpec {
        text,
        base_voice,
        variant,
        female,
        rate_wpm,
        pitch,
        word_gap,
        level_dbfs,
    }
}

/// The installed espeak-ng's version (e.g. "1.51"), or `None` when it cannot be run.
pub fn espeak_version() -> Option<String> {
    let out = Command::new(ESPEAK_BIN)
        .arg("--version")
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next()?.trim();
    // "eSpeak NG text-to-speech: 1.51  Data at: /usr/lib/..."
    let after = line.split_once(':').map(|(_, r)| r).unwrap_or(line);
    let version = after.split_whitespace().next().unwrap_or("").to_string();
    if version.is_empty() {
        Some(line.to_string())
    } else {
        Some(version)
    }
}

/// Runs espeak-ng for `spec`, writing to `wav` (removed afterwards), and returns its samples
/// at espeak-ng's own rate.
pub fn espeak_synth(spec: &PhraseSpec, wav: &Path) -> Result<(Vec<f32>, u32)> {
    let out = Command::new(ESPEAK_BIN)
        .arg("-v")
        .arg(spec.voice())
        .arg("-s")
        .arg(spec.rate_wpm.to_string())
        .arg("-p")
        .arg(spec.pitch.to_string())
        .arg("-g")
        .arg(spec.word_gap.to_string())
        .arg("-w")
        .arg(wav)
        .arg(&spec.text)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .with_context(|| format!("cannot run {ESPEAK_BIN}"))?;
    if !out.status.success() {
        let _ = std::fs::remove_file(wav);
        bail!(
            "{ESPEAK_BIN} -v {} failed ({}): {}",
            spec.voice(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let audio = stylegestures::audio::read_wav(wav);
    let _ = std::fs::remove_file(wav);
    let audio = audio?;
    if audio.samples.is_empty() {
        return Err(anyhow!("{ESPEAK_BIN} wrote no audio for '{}'", spec.text));
    }
    Ok((audio.samples, audio.sample_rate))
}

/// The voices of [`BASE_VOICES`] x [`VARIANTS`] whose base voice espeak-ng accepts (each base is
/// tried once with a one-word text in `tmp_dir`).
pub fn probe_voices(tmp_dir: &Path) -> Vec<(String, String, bool)> {
    let mut out = Vec::new();
    for (i, base) in BASE_VOICES.iter().enumerate() {
        let spec = PhraseSpec {
            text: "hello".into(),
            base_voice: base.to_string(),
            variant: "m1".into(),
            female: false,
            rate_wpm: 160,
            pitch: 50,
            word_gap: 0,
            level_dbfs: -20.0,
        };
        let wav = tmp_dir.join(format!("probe_{i}.wav"));
        if espeak_synth(&spec, &wav).is_ok() {
            for (v, female) in VARIANTS {
                out.push((base.to_string(), v.to_string(), *female));
            }
        }
    }
    out
}

/// Cuts leading and trailing near-silence (below -60 dBFS), keeping `margin` samples.
pub fn trim_silence(samples: &[f32], margin: usize) -> &[f32] {
    let thr = 1e-3f32;
    let first = samples.iter().position(|x| x.abs() > thr);
    let last = samples.iter().rposition(|x| x.abs() > thr);
    match (first, last) {
        (Some(a), Some(b)) if b >= a => {
            let a = a.saturating_sub(margin);
            let b = (b + margin + 1).min(samples.len());
            &samples[a..b]
        }
        _ => &samples[0..0],
    }
}

/// Scales `x` so that its RMS over samples above -50 dBFS (the voiced part) is `level_dbfs`,
/// then lowers it if needed so the peak stays below 0.95. Returns the applied gain.
pub fn normalize_level(x: &mut [f32], level_dbfs: f64) -> f64 {
    let thr = 10f64.powf(-50.0 / 20.0);
    let (mut s2, mut n) = (0f64, 0usize);
    let mut peak = 0f64;
    for &v in x.iter() {
        let a = (v as f64).abs();
        peak = peak.max(a);
        if a > thr {
            s2 += a * a;
            n += 1;
        }
    }
    if n == 0 || peak <= 0.0 {
        return 1.0;
    }
    let rms = (s2 / n as f64).sqrt();
    let mut gain = 10f64.powf(level_dbfs / 20.0) / rms;
    if peak * gain > 0.95 {
        gain = 0.95 / peak;
    }
    for v in x.iter_mut() {
        *v = (*v as f64 * gain) as f32;
    }
    gain
}

/// Rough syllable count of English text (vowel groups per word, at least one per word).
pub fn syllable_count(text: &str) -> usize {
    let mut total = 0;
    for word in text.split_whitespace() {
        let w: Vec<char> = word
            .chars()
            .filter(|c| c.is_ascii_alphabetic())
            .map(|c| c.to_ascii_lowercase())
            .collect();
        if w.is_empty() {
            continue;
        }
        let is_v = |c: char| matches!(c, 'a' | 'e' | 'i' | 'o' | 'u' | 'y');
        let mut groups = 0;
        let mut prev = false;
        for &c in &w {
            let v = is_v(c);
            if v && !prev {
                groups += 1;
            }
            prev = v;
        }
        if w.len() > 2 && w.last() == Some(&'e') && groups > 1 {
            groups -= 1;
        }
        total += groups.max(1);
    }
    total.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phrases_vary_within_ranges() {
        let voices = vec![("en-us".to_string(), "f3".to_string(), true)];
        let mut rng = Pcg32::new(3);
        for _ in 0..200 {
            let p = random_phrase(&mut rng, &voices);
            assert!((120..=200).contains(&p.rate_wpm));
            assert!((30..=70).contains(&p.pitch));
            assert!(!p.text.is_empty());
        }
        assert!(SENTENCES.len() >= 60);
        assert_eq!(syllable_count("Hello there, everyone."), 6);
    }

    #[test]
    fn trims_and_normalizes() {
        let mut x = vec![0.0f32; 100];
        x[40] = 0.5;
        x[60] = -0.5;
        assert_eq!(trim_silence(&x, 2).len(), 25);
        assert!(trim_silence(&[0.0; 10], 2).is_empty());
        let mut y = vec![0.1f32, -0.1, 0.1, -0.1];
        normalize_level(&mut y, -40.0);
        assert!((y[0] - 0.01).abs() < 1e-6);
    }
}
