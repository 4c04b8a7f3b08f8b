//! Does the motion go with the speech? The speech/pause arm-motion ratio of a model's samples,
//! and of the ground truth where there is one.
//!
//! The measure (the one the issues quote):
//! - audio loudness: RMS of each 50 ms frame (20 fps) of the mono signal;
//! - speech frames: frame t and its two neighbours on each side are all above -40 dBFS RMS
//!   (0.01); pause frames: no frame within 0.75 s (15 frames) is above it;
//! - motion: arm displacement over 0.25 s, the summed absolute change of every rotation
//!   channel of the Arm, ForeArm and Hand joints (both sides, BVH Euler degrees) between
//!   frames t and t + 5 at 20 fps;
//! - the ratio: mean motion in speech frames over mean motion in pause frames.
//!
//! Ground-truth BVHs at a multiple of 20 fps are decimated to 20 fps first (every k-th frame).
//!
//! Beside it, from joint positions ([`crate::motion::stats`]): the mean jerk of the samples and
//! of the ground truth, the Hellinger distance between their root-relative speed histograms
//! (1 cm/s bins to 50 cm/s), and beat alignment: the hands' motion beats (local minima of
//! their speed) scored by a Gaussian (sigma 0.3 s) of the distance to the nearest audio
//! onset, against the file's own audio and against another file's (mismatched) audio, which
//! must score lower if the beats follow the speech. Jerk and speeds are also given over the
//! joints the model drives (its pose joints) alone: the others it holds still, and where the
//! ground truth moves them (the demo data's capture noise on the legs) they lower the
//! all-joint jerk and raise the all-joint distance whatever the model does. Audio onsets: 20
//! fps frames above -40 dBFS whose loudness rose by at least 3 dB from the frame before, at a
//! local maximum of that rise.

use crate::audio::read_wav;
use crate::motion::bvh::Bvh;
use crate::motion::stats::{beat_alignment, hellinger, motion_figures, BEAT_SIGMA_S};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use stylegestures_runtime::Model;

pub use crate::audio::loudness::{audio_onsets_s, frame_rms, FPS, SPEECH_RMS};
/// Displacement lag, frames (0.25 s).
pub const LAG: usize = 5;
/// Neighbours on each side that must be loud for a speech frame.
const SPEECH_HALF_WIDTH: usize = 2;
/// Frames on each side that must be quiet for a pause frame (0.75 s).
const PAUSE_HALF_WIDTH: usize = 15;
/// Fewest speech and pause frames for a ratio.
const MIN_FRAMES: usize = 20;

/// The arm rotation channels (Arm, ForeArm, Hand joints) of every frame.
pub fn arm_channels(bvh: &Bvh) -> Vec<Vec<f64>> {
    let cols: Vec<usize> = bvh
        .joints
        .iter()
        .filter(|j| ["Arm", "Hand"].iter().any(|k| j.name.contains(k)))
        .filter_map(|j| j.rotation_columns())
        .flatten()
        .collect();
    (0..bvh.frames())
        .map(|f| cols.iter().map(|&c| bvh.frame(f)[c]).collect())
        .collect()
}

/// A file without enough speech or pause frames for a ratio.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooFewFrames {
    pub speech: usize,
    pub pause: usize,
}

impl std::fmt::Display for TooFewFrames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "too few speech ({}) or pause ({}) frames for a ratio (need {MIN_FRAMES} of each: \
             pauses of at least 1.5 s)",
            self.speech, self.pause
        )
    }
}

impl std::error::Error for TooFewFrames {}

/// The speech/pause ratio of `arms` (20 fps rows) against the loudness `rms` (20 fps).
pub fn speech_pause_ratio(rms: &[f64], arms: &[Vec<f64>]) -> Result<f64> {
    let n = rms.len().min(arms.len()).saturating_sub(LAG);
    let loud: Vec<bool> = rms.iter().map(|&r| r > SPEECH_RMS).collect();
    let window =
        |i: usize, half: usize| &loud[i.saturating_sub(half)..(i + half + 1).min(loud.len())];
    let (mut speech, mut pause) = ((0.0, 0usize), (0.0, 0usize));
    for i in 0..n {
        let motion: f64 = arms[i + LAG]
            .iter()
            .zip(&arms[i])
            .map(|(a, b)| (a - b).abs())
            .sum();
        if window(i, SPEECH_HALF_WIDTH).iter().all(|&l| l) {
            speech = (speech.0 + motion, speech.1 + 1);
        } else if !window(i, PAUSE_HALF_WIDTH).iter().any(|&l| l) {
            pause = (pause.0 + motion, pause.1 + 1);
        }
    }
    if speech.1 < MIN_FRAMES || pause.1 < MIN_FRAMES {
        return Err(TooFewFrames {
            speech: speech.1,
            pause: pause.1,
        }
        .into());
    }
    Ok((speech.0 / speech.1 as f64) / (pause.0 / pause.1 as f64).max(1e-9))
}

/// `bvh` at 20 fps (every k-th frame at a multiple of 20, else interpolated).
pub fn at_measure_rate(bvh: &Bvh) -> Result<Bvh> {
    crate::motion::resample::resample(bvh, FPS)
}

/// The figures of one speech file.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FileRatios {
    pub file: PathBuf,
    /// The sampling temperature of every sample.
    pub temperature: f32,
    /// The ground truth's speech/pause ratio, where there is a BVH for the file.
    pub ground_truth: Option<f64>,
    /// The model's speech/pause ratio, one per seed.
    pub model: Vec<f64>,
    /// The ground truth's mean jerk (BVH units per s^3, at 20 fps).
    pub ground_truth_jerk: Option<f64>,
    /// The samples' mean jerk, one per seed.
    pub model_jerk: Vec<f64>,
    /// Hellinger distance of each sample's speed histogram to the ground truth's (empty
    /// without a ground truth).
    pub speed_hellinger: Vec<f64>,
    /// The ground truth's mean jerk over the joints the model drives.
    pub ground_truth_jerk_driven: Option<f64>,
    /// The samples' mean jerk over the joints the model drives, one per seed.
    pub model_jerk_driven: Vec<f64>,
    /// As `speed_hellinger`, over the joints the model drives.
    pub speed_hellinger_driven: Vec<f64>,
    /// The ground truth's beat alignment with its own audio.
    pub ground_truth_beats: Option<f64>,
    /// Each sample's beat alignment with the audio it was made from.
    pub beat_alignment: Vec<f64>,
    /// Each sample's beat alignment with another file's audio (empty with one file).
    pub beat_alignment_mismatched: Vec<f64>,
    /// The audio onsets of this file (seconds), for scoring another file against them.
    #[serde(skip)]
    pub onsets_s: Vec<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

impl FileRatios {
    /// The mean speech/pause ratio of the samples.
    pub fn mean(&self) -> f64 {
        mean(&self.model)
    }

    /// One line for a person: the ratios, jerks and the speed-histogram distance.
    pub fn summary_line(&self) -> String {
        let ratios = self
            .model
            .iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(" ");
        let lowest = self.model.iter().copied().fold(f64::INFINITY, f64::min);
        let beats = if self.beat_alignment_mismatched.is_empty() {
            format!("; beats {:.3}", mean(&self.beat_alignment))
        } else {
            format!(
                "; beats {:.3} (mismatched audio {:.3})",
                mean(&self.beat_alignment),
                mean(&self.beat_alignment_mismatched)
            )
        };
        let truth_beats = self
            .ground_truth_beats
            .map_or(String::new(), |b| format!(", ground truth beats {b:.3}"));
        let driven_jerk = match self.ground_truth_jerk_driven {
            Some(gj) if !self.model_jerk_driven.is_empty() => format!(
                " (driven joints {gj:.0}, {:.0})",
                mean(&self.model_jerk_driven)
            ),
            _ => String::new(),
        };
        let driven_hellinger = if self.speed_hellinger_driven.is_empty() {
            String::new()
        } else {
            format!(" (driven joints {:.3})", mean(&self.speed_hellinger_driven))
        };
        match (self.ground_truth, self.ground_truth_jerk) {
            (Some(g), Some(gj)) => format!(
                "{}: speech/pause ground truth {g:.2}, model {ratios} (mean {:.2}, lowest {:.0}% of \
                 the ground truth); jerk ground truth {gj:.0}, model {:.0}{driven_jerk}; speed \
                 Hellinger {:.3}{driven_hellinger}{beats}{truth_beats}",
                self.file.display(),
                self.mean(),
                100.0 * lowest / g,
                mean(&self.model_jerk),
                mean(&self.speed_hellinger),
            ),
            _ => format!(
                "{}: speech/pause model {ratios} (mean {:.2}); jerk {:.0}{beats}",
                self.file.display(),
                self.mean(),
                mean(&self.model_jerk),
            ),
        }
    }
}

/// A sample's ratio counts as following the speech as its ground truth does when it reaches
/// this share of the ground truth's ratio (the bundled model's target, docs/training.md).
pub const GROUND_TRUTH_SHARE: f64 = 0.7;

/// Mean over files of each file's mean sample figure divided by its ground truth's.
fn mean_ratio_to_truth(
    files: &[&FileRatios],
    model: impl Fn(&FileRatios) -> f64,
    truth: impl Fn(&FileRatios) -> Option<f64>,
) -> f64 {
    mean(
        &files
            .iter()
            .filter_map(|r| Some(model(r) / truth(r)?))
            .collect::<Vec<_>>(),
    )
}

/// The figures over all files: the held-out files' means against their ground truth, and the
/// other files' ratios.
pub fn summary_text(results: &[FileRatios]) -> String {
    let (held, other): (Vec<&FileRatios>, Vec<&FileRatios>) =
        results.iter().partition(|r| r.ground_truth.is_some());
    let mut s = String::new();
    if !held.is_empty() {
        let reaching = held
            .iter()
            .filter(|r| {
                let g = r.ground_truth.unwrap_or(f64::INFINITY);
                r.model.iter().all(|&m| m >= GROUND_TRUTH_SHARE * g)
            })
            .count();
        let all = |f: fn(&FileRatios) -> &Vec<f64>| {
            mean(&held.iter().map(|r| mean(f(r))).collect::<Vec<_>>())
        };
        let truth = |f: fn(&FileRatios) -> Option<f64>| {
            mean(&held.iter().filter_map(|r| f(r)).collect::<Vec<_>>())
        };
        s.push_str(&format!(
            "held-out files ({}): speech/pause {:.2} (ground truth {:.2}); every seed at {:.0}% of \
             the ground truth's or more on {reaching} of {} files\n",
            held.len(),
            all(|r| &r.model),
            truth(|r| r.ground_truth),
            100.0 * GROUND_TRUTH_SHARE,
            held.len(),
        ));
        s.push_str(&format!(
            "  jerk {:.2}x the ground truth's (driven joints {:.2}x); speed Hellinger {:.3} \
             (driven joints {:.3}); beats {:.3} (mismatched audio {:.3}, ground truth {:.3})\n",
            mean_ratio_to_truth(&held, |r| mean(&r.model_jerk), |r| r.ground_truth_jerk),
            mean_ratio_to_truth(
                &held,
                |r| mean(&r.model_jerk_driven),
                |r| r.ground_truth_jerk_driven
            ),
            all(|r| &r.speed_hellinger),
            all(|r| &r.speed_hellinger_driven),
            all(|r| &r.beat_alignment),
            all(|r| &r.beat_alignment_mismatched),
            truth(|r| r.ground_truth_beats),
        ));
    }
    for r in &other {
        let lowest = r.model.iter().copied().fold(f64::INFINITY, f64::min);
        s.push_str(&format!(
            "{}: speech/pause {:.2} (lowest seed {lowest:.2})\n",
            r.file.display(),
            r.mean()
        ));
    }
    s
}

/// Samples `model` on `wav` for each seed at `temperature` and scores each sample; with
/// `truth`, scores that BVH too. `mismatched_onsets` are another file's audio onsets.
pub fn evaluate_file(
    model: &Model<'_>,
    wav: &Path,
    truth: Option<&Path>,
    seeds: &[u64],
    temperature: f32,
    mismatched_onsets: Option<&[f64]>,
) -> Result<FileRatios> {
    let model_fps = model.blob().features.fps as f64;
    if (model_fps - FPS).abs() > 1e-6 {
        bail!("the model runs at {model_fps} fps; the measure needs 20 fps");
    }
    let driven = driven_joints(model);
    let driven: Vec<&str> = driven.iter().map(String::as_str).collect();
    let audio = read_wav(wav)?;
    let rms = frame_rms(&audio);
    let onsets = audio_onsets_s(&rms);
    let truth = match truth {
        Some(path) => {
            let bvh = at_measure_rate(&Bvh::from_file(path)?)
                .with_context(|| format!("{}", path.display()))?;
            let ratio = speech_pause_ratio(&rms, &arm_channels(&bvh))
                .with_context(|| format!("{}", path.display()))?;
            Some((ratio, motion_figures(&bvh, &driven)))
        }
        None => None,
    };
    let mut out = FileRatios {
        file: wav.to_path_buf(),
        temperature,
        ground_truth: truth.as_ref().map(|t| t.0),
        model: Vec::new(),
        ground_truth_jerk: truth.as_ref().map(|t| t.1.jerk),
        model_jerk: Vec::new(),
        speed_hellinger: Vec::new(),
        ground_truth_jerk_driven: truth
            .as_ref()
            .and_then(|t| t.1.subset.as_ref())
            .map(|s| s.jerk),
        model_jerk_driven: Vec::new(),
        speed_hellinger_driven: Vec::new(),
        ground_truth_beats: truth
            .as_ref()
            .map(|t| beat_alignment(&t.1.beats_s, &onsets, BEAT_SIGMA_S)),
        beat_alignment: Vec::new(),
        beat_alignment_mismatched: Vec::new(),
        onsets_s: Vec::new(),
    };
    for &seed in seeds {
        let sample = (|| {
            let poses = crate::flow::synthesis::synth_audio(model, &audio, seed, temperature)?;
            let bvh = crate::flow::to_bvh::poses_to_motion(model, &poses)?;
            Ok::<_, anyhow::Error>((speech_pause_ratio(&rms, &arm_channels(&bvh))?, bvh))
        })()
        .with_context(|| format!("{}, seed {seed}", wav.display()))?;
        let fig = motion_figures(&sample.1, &driven);
        out.model.push(sample.0);
        out.model_jerk.push(fig.jerk);
        if let Some(sub) = &fig.subset {
            out.model_jerk_driven.push(sub.jerk);
        }
        if let Some((_, truth_fig)) = &truth {
            out.speed_hellinger
                .push(hellinger(&fig.speeds, &truth_fig.speeds));
            if let (Some(a), Some(b)) = (&fig.subset, &truth_fig.subset) {
                out.speed_hellinger_driven
                    .push(hellinger(&a.speeds, &b.speeds));
            }
        }
        out.beat_alignment
            .push(beat_alignment(&fig.beats_s, &onsets, BEAT_SIGMA_S));
        if let Some(other) = mismatched_onsets {
            out.beat_alignment_mismatched
                .push(beat_alignment(&fig.beats_s, other, BEAT_SIGMA_S));
        }
    }
    out.onsets_s = onsets;
    Ok(out)
}

/// The names of the joints whose rotations the model generates (none without a skeleton).
pub fn driven_joints(model: &Model<'_>) -> Vec<String> {
    model.blob().skeleton.as_ref().map_or(Vec::new(), |sk| {
        sk.pose_joints
            .split('\n')
            .filter(|n| !n.is_empty())
            .map(str::to_owned)
            .collect()
    })
}

/// The held-out files of a `make-demo-data`-style folder (`heldout.txt`), as (wav, bvh) pairs.
pub fn heldout_pairs(data_dir: &Path) -> Result<Vec<(PathBuf, PathBuf)>> {
    let names = crate::io::files::read_name_list(&data_dir.join("heldout.txt"))?;
    Ok(names
        .iter()
        .map(|name| {
            (
                data_dir.join("audio").join(format!("{name}.wav")),
                data_dir.join("bvh").join(format!("{name}.bvh")),
            )
        })
        .collect())
}

/// Scores the held-out files of `data` (with their ground truth) and then each of `wavs`,
/// calling `on_file` as each is done. A held-out file without enough speech or pause for a
/// ratio is passed to `on_skip` with the reason and left out; any other failure, and any
/// failure of a file in `wavs`, is an error. It is an error when nothing could be scored.
pub fn evaluate_all(
    model: &Model<'_>,
    data: Option<&Path>,
    wavs: &[PathBuf],
    seeds: &[u64],
    temperature: f32,
    mut on_file: impl FnMut(&FileRatios),
    mut on_skip: impl FnMut(&Path, &str),
) -> Result<Vec<FileRatios>> {
    let mut files: Vec<(PathBuf, Option<PathBuf>)> = Vec::new();
    if let Some(d) = data {
        files.extend(heldout_pairs(d)?.into_iter().map(|(w, b)| (w, Some(b))));
    }
    files.extend(wavs.iter().map(|w| (w.clone(), None)));
    // Mismatched audio for beat alignment: each file's beats against the previous file's
    // onsets, the first file's against the last file's (read here; the others come with
    // their own results).
    let mut previous = match files.last() {
        Some((last, _)) if files.len() > 1 => Some(audio_onsets_s(&frame_rms(&read_wav(last)?))),
        _ => None,
    };
    let mut out = Vec::new();
    for (wav, truth) in &files {
        match evaluate_file(
            model,
            wav,
            truth.as_deref(),
            seeds,
            temperature,
            previous.as_deref(),
        ) {
            Ok(r) => {
                if previous.is_some() {
                    previous = Some(r.onsets_s.clone());
                }
                on_file(&r);
                out.push(r);
            }
            Err(e) if truth.is_some() && e.downcast_ref::<TooFewFrames>().is_some() => {
                on_skip(wav, &format!("{e:#}"));
            }
            Err(e) => return Err(e),
        }
    }
    if out.is_empty() {
        bail!("no file could be scored");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 200 frames: speech in [60, 120), pauses elsewhere; one arm channel moving by `speech`
    /// per frame in speech and `pause` per frame elsewhere (a zig-zag, so displacement over
    /// 5 frames is one step's size).
    fn scene(speech: f64, pause: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
        let rms: Vec<f64> = (0..200)
            .map(|i| if (60..120).contains(&i) { 0.1 } else { 0.001 })
            .collect();
        let arms = (0..200)
            .map(|i| {
                let step = if (60..120).contains(&i) {
                    speech
                } else {
                    pause
                };
                vec![if i % 2 == 0 { 0.0 } else { step }]
            })
            .collect();
        (rms, arms)
    }

    #[test]
    fn ratio_of_speech_to_pause_motion() {
        let (rms, arms) = scene(4.0, 1.0);
        let r = speech_pause_ratio(&rms, &arms).unwrap();
        // Frames whose 5-frame displacement straddles a boundary mix the two sizes; all
        // others give exactly 4 (speech) and 1 (pause).
        assert!((r - 4.0).abs() < 0.3, "ratio {r}");
        let (rms, arms) = scene(1.0, 1.0);
        assert!((speech_pause_ratio(&rms, &arms).unwrap() - 1.0).abs() < 0.1);
    }

    #[test]
    fn too_little_speech_or_pause_is_its_own_error() {
        let rms = vec![0.1; 100];
        let arms = vec![vec![0.0]; 100];
        let e = speech_pause_ratio(&rms, &arms).unwrap_err();
        assert!(e.downcast_ref::<TooFewFrames>().is_some(), "{e}");
        assert!(speech_pause_ratio(&[], &[]).is_err());
    }

    fn scored(file: &str, truth: Option<f64>, model: &[f64]) -> FileRatios {
        FileRatios {
            file: PathBuf::from(file),
            temperature: 1.0,
            ground_truth: truth,
            model: model.to_vec(),
            ground_truth_jerk: truth.map(|_| 100.0),
            model_jerk: vec![150.0; model.len()],
            speed_hellinger: vec![0.2; model.len()],
            ground_truth_jerk_driven: truth.map(|_| 200.0),
            model_jerk_driven: vec![400.0; model.len()],
            speed_hellinger_driven: vec![0.1; model.len()],
            ground_truth_beats: truth.map(|_| 0.8),
            beat_alignment: vec![0.7; model.len()],
            beat_alignment_mismatched: vec![0.6; model.len()],
            onsets_s: Vec::new(),
        }
    }

    #[test]
    fn the_summary_counts_files_whose_every_seed_reaches_the_share() {
        let results = [
            scored("a.wav", Some(10.0), &[7.0, 9.0]),
            scored("b.wav", Some(10.0), &[8.0, 6.8]),
            scored("real.wav", None, &[3.0, 2.0]),
        ];
        let text = summary_text(&results);
        assert!(
            text.contains(
                "held-out files (2): speech/pause 7.70 (ground truth 10.00); every seed at 70% \
                 of the ground truth's or more on 1 of 2 files"
            ),
            "{text}"
        );
        assert!(
            text.contains("jerk 1.50x the ground truth's (driven joints 2.00x)"),
            "{text}"
        );
        assert!(
            text.contains("speed Hellinger 0.200 (driven joints 0.100)"),
            "{text}"
        );
        assert!(
            text.contains("real.wav: speech/pause 2.50 (lowest seed 2.00)"),
            "{text}"
        );
    }
}
