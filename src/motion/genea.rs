//! The GENEA challenges' objective measures of generated motion against reference motion
//! (the measures of genea-workshop/genea_numerical_evaluations, and beat consistency as in
//! the BEAT/EMAGE tools), on joint positions from forward kinematics of every joint, in the
//! BVH's units:
//!
//! * average jerk `|Δ³p| fps³` and acceleration `|Δ²p| fps²`: mean over frames and joints per
//!   file, then mean and standard deviation over files;
//! * speed histograms of `|Δp| fps` over all frames, overall and per joint, in bins of 1 unit/s
//!   from 0 to 50 whose last bin also holds everything faster (as ../shared/tools/bvhfk.py),
//!   pooled over the files of a side; their Hellinger distance `sqrt(1 - Σ sqrt(p q))`;
//! * beat consistency: for each audio onset, `exp(-d² / (2 · 0.3²))` with `d` the time to the
//!   nearest motion beat, averaged over onsets; motion beats are local minima of the mean hand
//!   speed after a stroke (a peak above a tenth of the file's 95th-percentile hand speed within
//!   the 0.5 s before); scored against the motion's own audio and against another file's;
//! * the first canonical correlation (CCA) of generated and reference positions, per pair of
//!   files of the same length.
//!
//! Both sides are compared at one frame rate: where they differ, the faster is brought to the
//! slower (every k-th frame for an integer ratio, else interpolated: `motion::resample`), and
//! the report says so.

use crate::motion::bvh::Bvh;
use crate::motion::stats::{hellinger, joint_positions, speed_histogram, BEAT_SIGMA_S};
use anyhow::{bail, Context, Result};
use glam::DVec3;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Histogram bins: 1 unit/s wide, up to 50 units/s.
pub const SPEED_BIN: f64 = 1.0;
pub const SPEED_TOP: f64 = 50.0;

/// The measures of one file.
#[derive(Debug, Clone, Serialize)]
pub struct FileMeasures {
    pub file: PathBuf,
    pub frames: usize,
    pub fps: f64,
    pub jerk: f64,
    pub acceleration: f64,
    /// Beat consistency with the file's own audio and with another file's (generated files
    /// with `--audio` only).
    pub beat_consistency: Option<f64>,
    pub beat_consistency_mismatched: Option<f64>,
    /// First canonical correlation with the reference file of the same index, where both
    /// have the same number of frames.
    pub cca: Option<f64>,
    /// The root's path and the feet's heights, where the skeleton has a root and feet.
    pub floor: Option<FloorMeasures>,
}

/// How the root travels over the floor and where the feet are (full-body motion: a root path
/// without jumps, feet on the floor), in the BVH's units.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FloorMeasures {
    /// The largest horizontal (x, z) move of the root between two frames.
    pub largest_root_step: f64,
    /// The root's horizontal path length per minute.
    pub travel_per_minute: f64,
    /// The lowest and highest height (y) of any joint whose name ends in "Foot".
    pub foot_height: [f64; 2],
    /// Foot skate: the mean horizontal speed (units/s, over half a second) of a foot while it
    /// stays on the floor, within [`FOOT_CONTACT_BAND`] of the file's lowest foot height, for
    /// that half second (a planted foot should not move).
    pub foot_skate: f64,
}

/// How far above its lowest height a foot still counts as on the floor (BVH units: 2 cm
/// for skeletons in cm).
pub const FOOT_CONTACT_BAND: f64 = 2.0;

/// [`FloorMeasures`] of positions whose joint `root` is the root and `feet` the feet.
pub fn floor_measures(
    positions: &[Vec<DVec3>],
    root: usize,
    feet: &[usize],
    fps: f64,
) -> Option<FloorMeasures> {
    if feet.is_empty() || positions.len() < 2 {
        return None;
    }
    let (mut largest, mut travel) = (0f64, 0f64);
    for w in positions.windows(2) {
        let d = w[1].get(root)? - *w[0].get(root)?;
        let step = d.x.hypot(d.z);
        largest = largest.max(step);
        travel += step;
    }
    let mut foot = [f64::INFINITY, f64::NEG_INFINITY];
    for f in positions {
        for &j in feet {
            let y = f.get(j)?.y;
            foot = [foot[0].min(y), foot[1].max(y)];
        }
    }
    // Over half a second, so that frame-to-frame jitter (capture noise) does not count as
    // motion but a sliding foot does.
    let span = (fps / 2.0).round().clamp(1.0, (positions.len() - 1) as f64) as usize;
    let (mut skate, mut contacts) = (0f64, 0usize);
    for w in positions.windows(span + 1) {
        for &j in feet {
            let on_floor = w
                .iter()
                .all(|f| f.get(j).is_some_and(|p| p.y <= foot[0] + FOOT_CONTACT_BAND));
            if on_floor {
                let (a, b) = (w[0].get(j)?, w[span].get(j)?);
                skate += (b.x - a.x).hypot(b.z - a.z) * fps / span as f64;
                contacts += 1;
            }
        }
    }
    let minutes = (positions.len() - 1) as f64 / fps / 60.0;
    Some(FloorMeasures {
        largest_root_step: largest,
        travel_per_minute: travel / minutes.max(1e-12),
        foot_height: foot,
        foot_skate: skate / contacts.max(1) as f64,
    })
}

/// Mean and standard deviation over files.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub std: f64,
}

fn spread(v: impl Iterator<Item = f64>) -> Spread {
    let v: Vec<f64> = v.collect();
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    Spread {
        mean,
        std: var.sqrt(),
    }
}

/// Everything `evaluate GENERATED.bvh... --reference REF` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub generated: Vec<FileMeasures>,
    pub reference: Vec<FileMeasures>,
    pub jerk: [Spread; 2],
    pub acceleration: [Spread; 2],
    /// Hellinger distance of the pooled speed histograms (all common joints).
    pub speed_hellinger: f64,
    /// Per common joint (by name), the Hellinger distance of its speed histograms.
    pub joint_speed_hellinger: Vec<(String, f64)>,
    /// Per common joint (as `joint_speed_hellinger`), its pooled speed histograms
    /// (generated, reference), for `--plot`; left out of the JSON.
    #[serde(skip)]
    pub joint_speed_histograms: Vec<[Vec<f64>; 2]>,
    pub speed_histogram_generated: Vec<f64>,
    pub speed_histogram_reference: Vec<f64>,
    pub beat_consistency: Option<Spread>,
    pub beat_consistency_mismatched: Option<Spread>,
    pub cca: Option<Spread>,
    /// What was done to make the two sides comparable (resampling), for the person reading.
    pub notes: Vec<String>,
}

/// The `.bvh` files of `path` (a file, or every `.bvh` in a folder, sorted by name).
pub fn bvh_files(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_dir() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("{}: cannot list", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
            .collect();
        v.sort();
        if v.is_empty() {
            bail!("{}: no .bvh files", path.display());
        }
        Ok(v)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

/// A motion ready to measure: positions of the joints both sides have, at the common rate.
struct Motion {
    file: PathBuf,
    fps: f64,
    /// `[frame][joint]`, joints in `common` order.
    positions: Vec<Vec<DVec3>>,
    /// Indices (into `common`) of the hand joints.
    hands: Vec<usize>,
    /// Index (into `common`) of the skeleton's root, if common, and of the feet.
    root: Option<usize>,
    feet: Vec<usize>,
}

fn load(path: &Path) -> Result<Bvh> {
    let bvh = Bvh::from_file(path)?;
    if bvh.frames() < 4 {
        bail!(
            "{}: {} frames; the measures need at least 4",
            path.display(),
            bvh.frames()
        );
    }
    if !(bvh.fps() > 0.0 && bvh.fps().is_finite()) {
        bail!(
            "{}: frame time {} is not positive",
            path.display(),
            bvh.frame_time
        );
    }
    Ok(bvh)
}

fn prepare(path: &Path, bvh: &Bvh, fps: f64, common: &[String]) -> Result<Motion> {
    let bvh = if (bvh.fps() - fps).abs() > 1e-6 * fps {
        crate::motion::resample::resample(bvh, fps)
            .with_context(|| format!("{}", path.display()))?
    } else {
        bvh.clone()
    };
    let index: Vec<usize> = common
        .iter()
        .map(|n| bvh.joint_index(n).expect("a common joint"))
        .collect();
    let all = joint_positions(&bvh);
    let positions = all
        .iter()
        .map(|f| index.iter().map(|&j| f[j]).collect())
        .collect();
    let ending = |suffix: &str| -> Vec<usize> {
        common
            .iter()
            .enumerate()
            .filter(|(_, n)| n.ends_with(suffix))
            .map(|(i, _)| i)
            .collect()
    };
    let hands = ending("Hand");
    let feet = ending("Foot");
    let root = bvh
        .joints
        .first()
        .and_then(|r| common.iter().position(|n| *n == r.name));
    Ok(Motion {
        file: path.to_path_buf(),
        fps,
        positions,
        hands,
        root,
        feet,
    })
}

/// Mean over frames and joints of `|Δⁿ p|`, times `fps^n` (n = 2: acceleration, 3: jerk).
pub fn mean_difference(positions: &[Vec<DVec3>], n: usize, fps: f64) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for w in positions.windows(n + 1) {
        // The joint index reaches into every frame of the window.
        #[allow(clippy::needless_range_loop)]
        for j in 0..w[0].len() {
            // Binomial coefficients of the n-th difference, signs alternating from the newest.
            let mut d = DVec3::ZERO;
            let mut c = 1.0;
            for k in 0..=n {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                d += sign * c * w[n - k][j];
                c = c * (n - k) as f64 / (k + 1) as f64;
            }
            sum += d.length();
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64 * fps.powi(n as i32)
    }
}

/// Motion beats (frames): local minima of the mean hand speed that follow a stroke, i.e. a
/// peak of at least a tenth of the motion's 95th-percentile hand speed within 0.5 s before.
pub fn hand_beats(positions: &[Vec<DVec3>], hands: &[usize], fps: f64) -> Vec<usize> {
    if hands.is_empty() {
        return Vec::new();
    }
    let speed: Vec<f64> = positions
        .windows(2)
        .map(|w| {
            hands
                .iter()
                .map(|&j| (w[1][j] - w[0][j]).length())
                .sum::<f64>()
                * fps
                / hands.len() as f64
        })
        .collect();
    let mut sorted = speed.clone();
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted.get(sorted.len() * 95 / 100).copied().unwrap_or(0.0);
    let threshold = 0.1 * p95;
    let window = (0.5 * fps).round().max(1.0) as usize;
    (1..speed.len().saturating_sub(1))
        .filter(|&t| speed[t] < speed[t - 1] && speed[t] <= speed[t + 1])
        .filter(|&t| {
            let peak = speed[t.saturating_sub(window)..t]
                .iter()
                .fold(0.0f64, |a, &b| a.max(b));
            threshold > 0.0 && peak >= threshold
        })
        .collect()
}

/// Beat consistency: the mean over `onsets_s` of `exp(-d² / (2 sigma²))`, `d` the time to the
/// nearest beat; 0 without onsets or beats.
pub fn beat_consistency(onsets_s: &[f64], beats_s: &[f64], sigma_s: f64) -> f64 {
    super::stats::mean_nearest_gaussian(onsets_s, beats_s, sigma_s)
}

/// The first canonical correlation of two multivariate series of the same length
/// (`[frame][feature]`): the largest correlation between a linear combination of `x`'s
/// features and one of `y`'s. Constant features are dropped; a small ridge (1e-9 of the
/// mean variance) keeps collinear ones from making the covariances singular.
pub fn first_canonical_correlation(x: &[Vec<f64>], y: &[Vec<f64>]) -> Option<f64> {
    let n = x.len();
    if n != y.len() || n < 3 {
        return None;
    }
    let centred = |m: &[Vec<f64>]| -> Vec<Vec<f64>> {
        let d = m[0].len();
        let mean: Vec<f64> = (0..d)
            .map(|k| m.iter().map(|r| r[k]).sum::<f64>() / n as f64)
            .collect();
        let keep: Vec<usize> = (0..d)
            .filter(|&k| {
                m.iter()
                    .any(|r| (r[k] - mean[k]).abs() > 1e-12 * (1.0 + mean[k].abs()))
            })
            .collect();
        m.iter()
            .map(|r| keep.iter().map(|&k| r[k] - mean[k]).collect())
            .collect()
    };
    let (x, y) = (centred(x), centred(y));
    let (dx, dy) = (x[0].len(), y[0].len());
    if dx == 0 || dy == 0 {
        return None;
    }
    let cov = |a: &[Vec<f64>], b: &[Vec<f64>], da: usize, db: usize| -> Vec<f64> {
        let mut c = vec![0.0; da * db];
        for (ra, rb) in a.iter().zip(b) {
            for i in 0..da {
                for j in 0..db {
                    c[i * db + j] += ra[i] * rb[j];
                }
            }
        }
        c.iter_mut().for_each(|v| *v /= (n - 1) as f64);
        c
    };
    let mut sxx = cov(&x, &x, dx, dx);
    let mut syy = cov(&y, &y, dy, dy);
    let sxy = cov(&x, &y, dx, dy);
    for (s, d) in [(&mut sxx, dx), (&mut syy, dy)] {
        let ridge = 1e-9 * (0..d).map(|i| s[i * d + i]).sum::<f64>() / d as f64;
        for i in 0..d {
            s[i * d + i] += ridge;
        }
    }
    let lx = cholesky(&sxx, dx)?;
    let ly = cholesky(&syy, dy)?;
    // M = Lx^-1 Sxy Ly^-T; its largest singular value is the first canonical correlation.
    let mut m = sxy.clone();
    for c in 0..dy {
        forward_solve(&lx, dx, &mut m, dy, c);
    }
    let mut mt = vec![0.0; dy * dx];
    for i in 0..dx {
        for j in 0..dy {
            mt[j * dx + i] = m[i * dy + j];
        }
    }
    for c in 0..dx {
        forward_solve(&ly, dy, &mut mt, dx, c);
    }
    // mt = (Lx^-1 Sxy Ly^-T)^T; power iteration on mt^T mt for the top singular value.
    let mut v = vec![1.0 / (dx as f64).sqrt(); dx];
    let mut sigma = 0.0;
    for _ in 0..500 {
        let u: Vec<f64> = (0..dy)
            .map(|j| (0..dx).map(|i| mt[j * dx + i] * v[i]).sum())
            .collect();
        let w: Vec<f64> = (0..dx)
            .map(|i| (0..dy).map(|j| mt[j * dx + i] * u[j]).sum())
            .collect();
        let norm = w.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm == 0.0 {
            return Some(0.0);
        }
        let next = norm.sqrt();
        v = w.iter().map(|a| a / norm).collect();
        if (next - sigma).abs() < 1e-12 {
            sigma = next;
            break;
        }
        sigma = next;
    }
    Some(sigma.min(1.0))
}

/// Lower-triangular `L` with `L Lᵀ = a` (`d x d`, row-major); `None` if not positive definite.
fn cholesky(a: &[f64], d: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * d + k] * l[j * d + k]).sum();
            if i == j {
                let v = a[i * d + i] - s;
                if v <= 0.0 {
                    return None;
                }
                l[i * d + i] = v.sqrt();
            } else {
                l[i * d + j] = (a[i * d + j] - s) / l[j * d + j];
            }
        }
    }
    Some(l)
}

/// Solves `L z = b` in place for column `c` of the `d x cols` matrix `b`.
fn forward_solve(l: &[f64], d: usize, b: &mut [f64], cols: usize, c: usize) {
    for i in 0..d {
        let s: f64 = (0..i).map(|k| l[i * d + k] * b[k * cols + c]).sum();
        b[i * cols + c] = (b[i * cols + c] - s) / l[i * d + i];
    }
}

/// What the first canonical correlation of `n` frames of two *independent* series with `p`
/// and `q` features tends to (Wachter's edge: the largest sample canonical correlation of
/// independent Gaussians is near `sqrt((sqrt(a (1 - b)) + sqrt(b (1 - a)))^2)` with `a = p / n`,
/// `b = q / n`), so a measured CCA can be read against chance. `None` where `n <= p + q`:
/// there a combination of one side always matches the other exactly, whatever the motion.
pub fn cca_chance_level(n: usize, p: usize, q: usize) -> Option<f64> {
    if n <= p + q {
        return None;
    }
    let (a, b) = (p as f64 / n as f64, q as f64 / n as f64);
    Some(((a * (1.0 - b)).sqrt() + (b * (1.0 - a)).sqrt()).min(1.0))
}

fn flat(positions: &[Vec<DVec3>]) -> Vec<Vec<f64>> {
    positions
        .iter()
        .map(|f| f.iter().flat_map(|p| p.to_array()).collect())
        .collect()
}

/// Compares generated motion with reference motion; `audio` (one per generated file, in the
/// same order, or none) adds beat consistency.
pub fn compare(generated: &[PathBuf], reference: &[PathBuf], audio: &[PathBuf]) -> Result<Report> {
    if generated.is_empty() || reference.is_empty() {
        bail!("give at least one generated and one reference BVH");
    }
    if !audio.is_empty() && audio.len() != generated.len() {
        bail!(
            "give one --audio per generated file ({} generated, {} audio)",
            generated.len(),
            audio.len()
        );
    }
    let gen: Vec<Bvh> = generated.iter().map(|p| load(p)).collect::<Result<_>>()?;
    let refs: Vec<Bvh> = reference.iter().map(|p| load(p)).collect::<Result<_>>()?;
    let mut notes = Vec::new();
    // One rate for all: the slowest.
    let fps = gen
        .iter()
        .chain(&refs)
        .map(Bvh::fps)
        .fold(f64::INFINITY, f64::min);
    // Files brought to the common rate, one note per (rate, method): a folder of 60 fps
    // references gives one line, not one per file.
    let mut brought: Vec<(String, Vec<String>)> = Vec::new();
    for (p, b) in generated
        .iter()
        .zip(&gen)
        .chain(reference.iter().zip(&refs))
    {
        if (b.fps() - fps).abs() > 1e-6 * fps {
            let ratio = b.fps() / fps;
            let how = if (ratio - ratio.round()).abs() <= 1e-3 * ratio.round() {
                "decimated"
            } else {
                "resampled (rotations by slerp)"
            };
            let what = format!(
                "{:.3} fps {how} to {fps:.3} fps to compare at one rate",
                b.fps()
            );
            let name = p.display().to_string();
            match brought.iter_mut().find(|(w, _)| *w == what) {
                Some((_, names)) => names.push(name),
                None => brought.push((what, vec![name])),
            }
        }
    }
    for (what, names) in brought {
        notes.push(match names.as_slice() {
            [one] => format!("{one}: {what}"),
            [first, .., last] => format!("{} files ({first} ... {last}): {what}", names.len()),
            [] => continue,
        });
    }
    // The joints every file has, in the first generated file's order.
    let common: Vec<String> = gen[0]
        .joints
        .iter()
        .map(|j| j.name.clone())
        .filter(|n| gen.iter().chain(&refs).all(|b| b.joint_index(n).is_some()))
        .collect();
    if common.is_empty() {
        bail!("the generated and reference skeletons have no joint names in common");
    }
    let missing = refs[0].joints.len() + gen[0].joints.len() - 2 * common.len();
    if missing > 0 {
        notes.push(format!(
            "{} joints compared (by name); {missing} joint entries of one side only left out",
            common.len()
        ));
    }
    let gm: Vec<Motion> = generated
        .iter()
        .zip(&gen)
        .map(|(p, b)| prepare(p, b, fps, &common))
        .collect::<Result<_>>()?;
    let rm: Vec<Motion> = reference
        .iter()
        .zip(&refs)
        .map(|(p, b)| prepare(p, b, fps, &common))
        .collect::<Result<_>>()?;

    let onsets: Vec<Vec<f64>> = audio
        .iter()
        .map(|a| {
            let audio = crate::audio::read_wav(a)?;
            Ok(crate::audio::loudness::audio_onsets_s(
                &crate::audio::loudness::frame_rms(&audio),
            ))
        })
        .collect::<Result<_>>()?;
    let measures =
        |m: &Motion, i: usize, pair: Option<&Motion>, with_audio: bool| -> FileMeasures {
            let beats: Vec<f64> = hand_beats(&m.positions, &m.hands, m.fps)
                .into_iter()
                .map(|f| f as f64 / m.fps)
                .collect();
            let (own, other) = if with_audio && !onsets.is_empty() {
                let own = beat_consistency(&onsets[i], &beats, BEAT_SIGMA_S);
                let other = (onsets.len() > 1).then(|| {
                    beat_consistency(&onsets[(i + 1) % onsets.len()], &beats, BEAT_SIGMA_S)
                });
                (Some(own), other)
            } else {
                (None, None)
            };
            FileMeasures {
                file: m.file.clone(),
                frames: m.positions.len(),
                fps: m.fps,
                jerk: mean_difference(&m.positions, 3, m.fps),
                acceleration: mean_difference(&m.positions, 2, m.fps),
                beat_consistency: own,
                beat_consistency_mismatched: other,
                cca: pair
                    .filter(|p| p.positions.len() == m.positions.len())
                    .filter(|p| {
                        let features = |m: &Motion| m.positions.first().map_or(0, Vec::len) * 3;
                        cca_chance_level(m.positions.len(), features(m), features(p)).is_some()
                    })
                    .and_then(|p| {
                        first_canonical_correlation(&flat(&m.positions), &flat(&p.positions))
                    }),
                floor: m
                    .root
                    .and_then(|r| floor_measures(&m.positions, r, &m.feet, m.fps)),
            }
        };
    let generated_m: Vec<FileMeasures> = gm
        .iter()
        .enumerate()
        .map(|(i, m)| measures(m, i, rm.get(i), true))
        .collect();
    // What CCA means at these sizes, once per size.
    let mut cca_notes = std::collections::BTreeSet::new();
    for (g, r) in gm.iter().zip(&rm) {
        let n = g.positions.len();
        if n != r.positions.len() {
            continue;
        }
        let f = g.positions.first().map_or(0, Vec::len) * 3;
        cca_notes.insert(match cca_chance_level(n, f, f) {
            None => format!(
                "CCA left out for {n}-frame files: with {f} position features a side it needs \
                 more than {} frames (below, any two motions give 1)",
                2 * f
            ),
            Some(c) => format!(
                "CCA of {n}-frame files ({f} position features a side): independent motion \
                 would give about {c:.2}"
            ),
        });
    }
    notes.extend(cca_notes);
    let reference_m: Vec<FileMeasures> = rm
        .iter()
        .enumerate()
        .map(|(i, m)| measures(m, i, None, false))
        .collect();

    // Pooled histograms: the files' frame pairs together.
    let pooled = |side: &[Motion], joint: Option<usize>| -> Vec<f64> {
        let mut sum: Vec<f64> = Vec::new();
        let mut total = 0.0;
        for m in side {
            let pos: Vec<Vec<DVec3>> = match joint {
                Some(j) => m.positions.iter().map(|f| vec![f[j]]).collect(),
                None => m.positions.clone(),
            };
            let count = (pos.len().saturating_sub(1) * pos[0].len()) as f64;
            let h = speed_histogram(&pos, m.fps, SPEED_BIN, SPEED_TOP);
            if sum.is_empty() {
                sum = vec![0.0; h.len()];
            }
            for (s, v) in sum.iter_mut().zip(&h) {
                *s += v * count;
            }
            total += count;
        }
        sum.iter_mut().for_each(|v| *v /= total.max(1.0));
        sum
    };
    let (hg, hr) = (pooled(&gm, None), pooled(&rm, None));
    let joint_speed_histograms: Vec<[Vec<f64>; 2]> = (0..common.len())
        .map(|j| [pooled(&gm, Some(j)), pooled(&rm, Some(j))])
        .collect();
    let joint_speed_hellinger = common
        .iter()
        .zip(&joint_speed_histograms)
        .map(|(n, [g, r])| (n.clone(), hellinger(g, r)))
        .collect();
    let opt_spread = |v: Vec<f64>| (!v.is_empty()).then(|| spread(v.into_iter()));
    Ok(Report {
        jerk: [
            spread(generated_m.iter().map(|m| m.jerk)),
            spread(reference_m.iter().map(|m| m.jerk)),
        ],
        acceleration: [
            spread(generated_m.iter().map(|m| m.acceleration)),
            spread(reference_m.iter().map(|m| m.acceleration)),
        ],
        speed_hellinger: hellinger(&hg, &hr),
        joint_speed_hellinger,
        joint_speed_histograms,
        speed_histogram_generated: hg,
        speed_histogram_reference: hr,
        beat_consistency: opt_spread(
            generated_m
                .iter()
                .filter_map(|m| m.beat_consistency)
                .collect(),
        ),
        beat_consistency_mismatched: opt_spread(
            generated_m
                .iter()
                .filter_map(|m| m.beat_consistency_mismatched)
                .collect(),
        ),
        cca: opt_spread(generated_m.iter().filter_map(|m| m.cca).collect()),
        generated: generated_m,
        reference: reference_m,
        notes,
    })
}

impl Report {
    /// The report for a person, one measure per line.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for n in &self.notes {
            s.push_str(&format!("note: {n}\n"));
        }
        let pair = |name: &str, v: &[Spread; 2]| {
            format!(
                "{name:<24} generated {:.1} (sd {:.1} over files), reference {:.1} (sd {:.1}), ratio {:.2}\n",
                v[0].mean,
                v[0].std,
                v[1].mean,
                v[1].std,
                v[0].mean / v[1].mean.max(1e-12)
            )
        };
        s.push_str(&format!(
            "{} generated and {} reference files\n",
            self.generated.len(),
            self.reference.len()
        ));
        s.push_str(&pair("jerk (units/s^3)", &self.jerk));
        s.push_str(&pair("acceleration (units/s^2)", &self.acceleration));
        s.push_str(&format!(
            "{:<24} {:.3} (0 = the same histogram, 1 = disjoint)\n",
            "speed Hellinger", self.speed_hellinger
        ));
        if let Some((worst, h)) = self
            .joint_speed_hellinger
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
        {
            s.push_str(&format!("{:<24} {worst} {h:.3}\n", "  the farthest joint"));
        }
        match (self.beat_consistency, self.beat_consistency_mismatched) {
            (Some(own), Some(other)) => s.push_str(&format!(
                "{:<24} {:.3} with its own audio, {:.3} with another file's\n",
                "beat consistency", own.mean, other.mean
            )),
            (Some(own), None) => s.push_str(&format!(
                "{:<24} {:.3} with its own audio\n",
                "beat consistency", own.mean
            )),
            _ => {}
        }
        if let Some(c) = self.cca {
            s.push_str(&format!("{:<24} {:.3} (sd {:.3})\n", "CCA", c.mean, c.std));
        }
        let floors = |side: &[FileMeasures]| -> Option<FloorMeasures> {
            let all: Vec<FloorMeasures> = side.iter().filter_map(|m| m.floor).collect();
            (!all.is_empty() && all.len() == side.len()).then(|| FloorMeasures {
                largest_root_step: all.iter().map(|f| f.largest_root_step).fold(0.0, f64::max),
                travel_per_minute: all.iter().map(|f| f.travel_per_minute).sum::<f64>()
                    / all.len() as f64,
                foot_height: [
                    all.iter()
                        .map(|f| f.foot_height[0])
                        .fold(f64::INFINITY, f64::min),
                    all.iter()
                        .map(|f| f.foot_height[1])
                        .fold(f64::NEG_INFINITY, f64::max),
                ],
                foot_skate: all.iter().map(|f| f.foot_skate).sum::<f64>() / all.len() as f64,
            })
        };
        if let (Some(g), Some(r)) = (floors(&self.generated), floors(&self.reference)) {
            s.push_str(&format!(
                "{:<24} generated {:.3}, reference {:.3} (largest per frame); travel {:.1} against {:.1} units/min\n",
                "root path", g.largest_root_step, r.largest_root_step, g.travel_per_minute, r.travel_per_minute
            ));
            s.push_str(&format!(
                "{:<24} generated {:.2}..{:.2}, reference {:.2}..{:.2}\n",
                "foot height",
                g.foot_height[0],
                g.foot_height[1],
                r.foot_height[0],
                r.foot_height[1]
            ));
            s.push_str(&format!(
                "{:<24} generated {:.2}, reference {:.2} units/s (a foot's speed while on the floor)\n",
                "foot skate", g.foot_skate, r.foot_skate
            ));
        }
        s
    }
}
