//! Loading a GENEA / Trinity style directory into a [`Dataset`].

use super::{Dataset, DatasetConfig, Sequence};
use anyhow::{anyhow, bail, Context, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use stylegestures::audio::{log_mel, read_wav};
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::pose::{self, PoseLayout};
use stylegestures::motion::root::{self, Body};
use stylegestures_runtime::frontend::MelConfig;

/// Files of `dir` whose extension is `ext` (case-insensitive), by stem. Entries whose names
/// are not UTF-8 are reported in `skipped`.
fn list_files(
    dir: &Path,
    ext: &str,
    skipped: &mut Vec<String>,
) -> Result<BTreeMap<String, PathBuf>> {
    let mut out = BTreeMap::new();
    let rd =
        std::fs::read_dir(dir).with_context(|| format!("reading directory {}", dir.display()))?;
    for entry in rd {
        let entry = entry.with_context(|| format!("reading directory {}", dir.display()))?;
        let path = entry.path();
        let is_ext = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case(ext));
        if !is_ext || !path.is_file() {
            continue;
        }
        match path.file_stem().and_then(|s| s.to_str()) {
            Some(stem) => {
                out.insert(stem.to_string(), path.clone());
            }
            None => skipped.push(format!("{}: the file name is not UTF-8", path.display())),
        }
    }
    Ok(out)
}

/// The held-out names: `DIR/heldout.txt` if it exists, else `cfg.heldout`, else the last name
/// when there are at least two. Every listed name must be one of `names`.
fn heldout_names(dir: &Path, cfg: &DatasetConfig, names: &[String]) -> Result<BTreeSet<String>> {
    let file = dir.join("heldout.txt");
    let (list, origin): (Vec<String>, String) = if file.is_file() {
        let list = stylegestures::io::files::read_name_list(&file)?;
        (list, file.display().to_string())
    } else if let Some(list) = &cfg.heldout {
        (list.clone(), "the configured held-out list".to_string())
    } else {
        let list = match names {
            [_, .., last] => vec![last.clone()],
            _ => Vec::new(),
        };
        (list, String::new())
    };
    let known: BTreeSet<&str> = names.iter().map(String::as_str).collect();
    let mut out = BTreeSet::new();
    for n in list {
        let stem = n
            .strip_suffix(".bvh")
            .or_else(|| n.strip_suffix(".wav"))
            .unwrap_or(&n);
        if !known.contains(stem) {
            bail!(
                "{origin}: held-out file '{n}' is not one of the matched files ({})",
                names.join(", ")
            );
        }
        out.insert(stem.to_string());
    }
    Ok(out)
}

/// The joints to look up: the configured ones (upper body), or the reference's full-body
/// joints plus the root, without the `ToeBase` joints where the skeleton has none.
fn joint_names(bvh: &Bvh, cfg: &DatasetConfig) -> Vec<String> {
    match cfg.body {
        Body::Upper => cfg.joints.clone(),
        Body::Full => {
            let mut names: Vec<String> = pose::FULL_BODY_JOINTS
                .iter()
                .filter(|n| !n.ends_with("ToeBase") || bvh.joint_index(n).is_some())
                .map(|n| n.to_string())
                .collect();
            if let Some(root) = bvh.joints.first() {
                names.push(root.name.clone());
            }
            names
        }
    }
}

/// The pose feature names: the joints' exponential maps, then for full body the root's six
/// travel features (the root is the layout's last joint: reverse hierarchy order).
fn pose_names(layout: &PoseLayout, body: Body) -> Vec<String> {
    let mut names = layout.feature_names();
    if let (Body::Full, Some(root)) = (body, layout.names.last()) {
        names.extend(root::root_feature_names(root));
    }
    names
}

/// One file's motion as pose features (and its mirrored copy's).
struct Prepared {
    pose: Vec<f32>,
    mirrored: Option<Vec<f32>>,
    /// The motion as the pose codes it, for the skeleton's constant channels.
    motion: Bvh,
    /// Hip-centric motion for the style feature where `motion` is not (full body).
    style_motion: Option<Bvh>,
    mirrored_style_motion: Option<Bvh>,
}

fn to_f32(v: Vec<f64>) -> Vec<f32> {
    v.into_iter().map(|x| x as f32).collect()
}

/// Hip-centric (root position and rotation zero), then mirrored: the reference's upper-body
/// pipeline. Where the joints name the root, only its position is zeroed: its rotation (the
/// body's sway about the hips) is then a pose joint like the others.
fn upper_body(mut motion: Bvh, layout: &PoseLayout, mirror: bool) -> Result<Prepared> {
    let root_is_posed = motion
        .joints
        .first()
        .is_some_and(|root| layout.names.contains(&root.name));
    if root_is_posed {
        pose::root_at_origin(&mut motion);
    } else {
        pose::hip_centric(&mut motion);
    }
    let feats = to_f32(pose::bvh_to_features(&motion, layout)?);
    let mirrored_motion = if mirror {
        Some(pose::mirror(&motion)?)
    } else {
        None
    };
    let mirrored = match &mirrored_motion {
        Some(m) => Some(to_f32(pose::bvh_to_features(m, layout)?)),
        None => None,
    };
    Ok(Prepared {
        pose: feats,
        mirrored,
        motion,
        style_motion: None,
        mirrored_style_motion: mirrored_motion,
    })
}

/// Mirrored, then the root's travel split off (the reference's full-body pipeline): each
/// frame's features are the joints' exponential maps (the root's relative to its heading),
/// then the root's offset and velocity ([`root::RootTrack`]).
fn full_body(motion: Bvh, layout: &PoseLayout, mirror: bool) -> Result<Prepared> {
    let hip_centric = |m: &Bvh| {
        let mut c = m.clone();
        pose::hip_centric(&mut c);
        c
    };
    let code = |mut m: Bvh| -> Result<(Vec<f32>, Bvh)> {
        let track = root::split_root(&mut m, root::POSITION_SMOOTHING, root::ROTATION_SMOOTHING)?;
        let joints = pose::bvh_to_features(&m, layout)?;
        let d = layout.dim();
        let mut out = Vec::with_capacity(m.frames() * (d + 6));
        for ((frame, offset), velocity) in joints
            .chunks_exact(d)
            .zip(&track.offset)
            .zip(&track.velocity)
        {
            out.extend(
                frame
                    .iter()
                    .chain(offset)
                    .chain(velocity)
                    .map(|&v| v as f32),
            );
        }
        Ok((out, m))
    };
    let style_motion = Some(hip_centric(&motion));
    let mirrored_raw = if mirror {
        Some(pose::mirror(&motion)?)
    } else {
        None
    };
    let mirrored_style_motion = mirrored_raw.as_ref().map(hip_centric);
    let (feats, motion) = code(motion)?;
    let mirrored = match mirrored_raw {
        Some(m) => Some(code(m)?.0),
        None => None,
    };
    Ok(Prepared {
        pose: feats,
        mirrored,
        motion,
        style_motion,
        mirrored_style_motion,
    })
}

/// One file pair, prepared but not standardised.
struct Loaded {
    motion: Bvh,
    layout: PoseLayout,
    pose: Vec<f32>,
    mirrored: Option<Vec<f32>>,
    control: Vec<f32>,
    /// The mirrored copy's control where it differs (a style channel of its own motion).
    mirrored_control: Option<Vec<f32>>,
    frames: usize,
}

fn load_pair(
    bvh_path: &Path,
    wav_path: &Path,
    cfg: &DatasetConfig,
    mel: &MelConfig,
    mirror: bool,
) -> Result<Loaded> {
    let mut bvh = Bvh::from_file(bvh_path)?;
    let ctx = || format!("BVH file {}", bvh_path.display());
    bvh.rename_joints(
        cfg.joint_map
            .iter()
            .map(|(from, to)| (from.as_str(), to.as_str())),
    )
    .map_err(|e| anyhow!("BVH file {}: {e}", bvh_path.display()))?;
    let names = joint_names(&bvh, cfg);
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let layout = if cfg.allow_missing_joints {
        PoseLayout::reference_order_present(&bvh, &names)
    } else {
        PoseLayout::reference_order(&bvh, &names)
    }
    .with_context(ctx)?;
    if layout.is_empty() {
        bail!(
            "BVH file {}: none of the joints {} is in the skeleton",
            bvh_path.display(),
            names.join(", ")
        );
    }
    // Every k-th frame where the rate is a multiple of the model's (the reference's way),
    // otherwise interpolated (30 fps GENEA 2022/2023 and ZEGGS data, 120 fps BEAT).
    let motion =
        stylegestures::motion::resample::resample(&bvh, cfg.fps as f64).with_context(ctx)?;
    drop(bvh);
    let prepared = match cfg.body {
        Body::Upper => upper_body(motion, &layout, mirror),
        Body::Full => full_body(motion, &layout, mirror),
    }
    .with_context(ctx)?;
    let Prepared {
        pose: feats,
        mirrored,
        motion,
        style_motion,
        mirrored_style_motion,
    } = prepared;
    let style_of = |m: &Bvh| -> Result<Option<Vec<f64>>> {
        cfg.style
            .map(|s| stylegestures::motion::style::style_feature(m, s))
            .transpose()
            .with_context(ctx)
    };
    let style = style_of(style_motion.as_ref().unwrap_or(&motion))?;
    let mirrored_style = match &mirrored_style_motion {
        Some(m) => style_of(m)?,
        None => None,
    };
    let audio = read_wav(wav_path)?;
    let control = log_mel(&audio, mel).with_context(|| {
        format!(
            "audio file {}: computing log-mel features",
            wav_path.display()
        )
    })?;
    let (d, bands) = (pose_names(&layout, cfg.body).len(), mel.n_mels);
    let frames = motion.frames().min(control.len() / bands.max(1));
    let cut = |mut v: Vec<f32>, dim: usize| {
        v.truncate(frames * dim);
        v
    };
    let control = cut(control, bands);
    // A style channel goes after the mel bands of every frame.
    let with_style = |style: &[f64]| -> Vec<f32> {
        control
            .chunks_exact(bands)
            .zip(style)
            .flat_map(|(mel, &s)| mel.iter().copied().chain([s as f32]))
            .collect()
    };
    let (control, mirrored_control) = match (&style, &mirrored_style) {
        (Some(s), m) => (with_style(s), m.as_deref().map(with_style)),
        (None, _) => (control, None),
    };
    Ok(Loaded {
        pose: cut(feats, d),
        mirrored: mirrored.map(|m| cut(m, d)),
        control,
        mirrored_control,
        frames,
        layout,
        motion,
    })
}

impl Dataset {
    /// Loads `DIR/bvh/NAME.bvh` + `DIR/audio/NAME.wav` pairs (see the module docs for the
    /// processing). Files without a partner are left out and listed in [`Dataset::skipped`]; it
    /// is an error when no pair matches. Held-out (validation) files: the names in
    /// `DIR/heldout.txt` (one per line, blank lines and `#` comments ignored) if it exists,
    /// otherwise `cfg.heldout`, otherwise the last name alphabetically when there are at least
    /// two pairs. All files must give the same pose features. Errors name the file; it is also
    /// an error when no training sequence is as long as one window. Shows a progress bar on a
    /// terminal.
    pub fn load(dir: &Path, cfg: &DatasetConfig) -> Result<Dataset> {
        cfg.validate()?;
        let mel = cfg.mel_config()?;
        let bvh_dir = dir.join("bvh");
        let audio_dir = dir.join("audio");
        for (sub, what) in [(&bvh_dir, "BVH"), (&audio_dir, "WAV")] {
            if !sub.is_dir() {
                bail!(
                    "{}: no such directory (expected {what} files there: DIR/bvh/NAME.bvh with DIR/audio/NAME.wav)",
                    sub.display()
                );
            }
        }
        let mut skipped = Vec::new();
        let bvhs = list_files(&bvh_dir, "bvh", &mut skipped)?;
        let wavs = list_files(&audio_dir, "wav", &mut skipped)?;
        let mut pairs: Vec<(String, PathBuf, PathBuf)> = Vec::new();
        let mut unmatched = Vec::new();
        for (name, p) in &bvhs {
            match wavs.get(name) {
                Some(w) => pairs.push((name.clone(), p.clone(), w.clone())),
                None => unmatched.push(format!(
                    "{}: no {}",
                    p.display(),
                    audio_dir.join(format!("{name}.wav")).display()
                )),
            }
        }
        for (name, p) in &wavs {
            if !bvhs.contains_key(name) {
                unmatched.push(format!(
                    "{}: no {}",
                    p.display(),
                    bvh_dir.join(format!("{name}.bvh")).display()
                ));
            }
        }
        if pairs.is_empty() {
            if unmatched.is_empty() {
                bail!(
                    "{}: no BVH files (and {}: no WAV files)",
                    bvh_dir.display(),
                    audio_dir.display()
                );
            }
            bail!(
                "no BVH file in {} has a WAV file of the same name in {}: {}",
                bvh_dir.display(),
                audio_dir.display(),
                unmatched.join("; ")
            );
        }
        skipped.extend(unmatched);
        let names: Vec<String> = pairs.iter().map(|p| p.0.clone()).collect();
        let heldout = heldout_names(dir, cfg, &names)?;
        if heldout.len() == pairs.len() {
            bail!(
                "{}: every file is held out for validation; nothing is left for training",
                dir.display()
            );
        }

        let bar = indicatif::ProgressBar::new(pairs.len() as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("loading data {bar:30} {pos}/{len} {msg}")
        {
            bar.set_style(style);
        }
        let mut train = Vec::new();
        let mut valid = Vec::new();
        let mut first: Option<(PathBuf, PoseLayout, Bvh)> = None;
        let mut first_train: Option<Bvh> = None;
        for (name, bvh_path, wav_path) in &pairs {
            bar.set_message(name.clone());
            let is_valid = heldout.contains(name);
            let l = load_pair(bvh_path, wav_path, cfg, &mel, cfg.mirror && !is_valid)?;
            match &first {
                None => first = Some((bvh_path.clone(), l.layout.clone(), l.motion.clone())),
                Some((p0, lay0, _)) => {
                    if l.layout.names != lay0.names {
                        bail!(
                            "BVH file {}: pose joints [{}] differ from those of {} [{}]",
                            bvh_path.display(),
                            l.layout.names.join(", "),
                            p0.display(),
                            lay0.names.join(", ")
                        );
                    }
                }
            }
            let seq = |pose: Vec<f32>, mirrored: bool, control: Vec<f32>| Sequence {
                name: name.clone(),
                mirrored,
                frames: l.frames,
                pose,
                control,
            };
            if is_valid {
                valid.push(seq(l.pose, false, l.control));
            } else {
                if first_train.is_none() {
                    first_train = Some(l.motion.clone());
                }
                match l.mirrored {
                    Some(m) => {
                        let mirrored_control =
                            l.mirrored_control.unwrap_or_else(|| l.control.clone());
                        train.push(seq(l.pose, false, l.control));
                        train.push(seq(m, true, mirrored_control));
                    }
                    None => train.push(seq(l.pose, false, l.control)),
                }
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        let (_, layout, _) = first.ok_or_else(|| anyhow!("no files loaded"))?;
        let skeleton = first_train.ok_or_else(|| anyhow!("no training files loaded"))?;
        // Before standardising: the style channel's raw values, for the blob's quantiles.
        let style_quantiles = cfg.style.and_then(|_| {
            let c = mel.n_mels + 1;
            stylegestures::motion::style::quantiles(
                train
                    .iter()
                    .flat_map(|s| s.control.chunks_exact(c).map(|f| f[c - 1] as f64)),
            )
        });
        let mut ds = Dataset::from_sequences(
            cfg.clone(),
            pose_names(&layout, cfg.body),
            mel.n_mels + usize::from(cfg.style.is_some()),
            train,
            valid,
        )
        .with_context(|| format!("preparing the data of {}", dir.display()))?;
        if ds.train_windows() == 0 {
            bail!(
                "{}: no training sequence has at least {} frames ({:.1} s) after aligning motion and audio: {}",
                dir.display(),
                cfg.window,
                cfg.window as f64 / cfg.fps as f64,
                ds.short_sequences.join(", ")
            );
        }
        ds.pose_joints = layout.names.clone();
        ds.skeleton_hierarchy = skeleton.hierarchy_text();
        ds.constant_frame = pose::constant_frame(&skeleton)
            .into_iter()
            .map(|v| v as f32)
            .collect();
        ds.skipped = skipped;
        ds.style_quantiles = style_quantiles;
        Ok(ds)
    }
}
