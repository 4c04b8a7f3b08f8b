//! `import-torch`: an original StyleGestures checkpoint plus its hparams (and optionally
//! scalers and a skeleton) into a weight blob.

use crate::flow::export::{build_blob, BlobMeta, Quant, SkeletonMeta};
use crate::import::state_dict::{flow_from_state_dict, TorchLayout};
use crate::import::{load_state_dict, Distribution, Hparams, NetworkModel};
use crate::motion::bvh::Bvh;
use crate::motion::pose::{constant_frame, PoseLayout, GENEA_JOINTS};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use stylegestures_weights::{CellType, PadMode, Prior};

/// The GENEA-style upper-body skeleton bundled with the project (all 15 joints).
pub static GENEA_SKELETON_BVH: &str = include_str!("../../assets/genea_upper_body.bvh");

/// Where the blob's skeleton comes from.
#[derive(Debug, Clone)]
pub enum SkeletonChoice {
    None,
    Bundled,
    File(PathBuf),
}

#[derive(Debug, Clone)]
pub struct ImportOptions {
    pub hparams: PathBuf,
    pub quant: Quant,
    pub sample_rate: u32,
    pub pad: PadMode,
    pub scalers: Option<PathBuf>,
    pub skeleton: SkeletonChoice,
    pub notes: String,
}

/// Scalers read from JSON (`{"pose_mean": [..], ...}`) or .npz with the same keys.
/// Reads one named array of a scaler file.
type ArrayGetter<'a> = Box<dyn FnMut(&str) -> Result<Vec<f32>> + 'a>;

fn read_scalers(path: &Path, meta: &mut BlobMeta) -> Result<()> {
    let is_npz = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let mut get: ArrayGetter<'_> = if is_npz {
        let arrays = crate::io::npy::read_npz(path)?;
        Box::new(move |k: &str| {
            arrays
                .get(k)
                .map(|a| a.data.clone())
                .with_context(|| format!("{}: no array {k}", path.display()))
        })
    } else {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not valid JSON", path.display()))?;
        Box::new(move |k: &str| {
            let arr = v
                .get(k)
                .and_then(|a| a.as_array())
                .with_context(|| format!("{}: no array {k}", path.display()))?;
            arr.iter()
                .map(|x| {
                    x.as_f64()
                        .map(|f| f as f32)
                        .with_context(|| format!("{}: {k} holds a non-number", path.display()))
                })
                .collect()
        })
    };
    let (d, c) = (meta.pose_mean.len(), meta.control_mean.len());
    for (key, len, slot) in [
        ("pose_mean", d, &mut meta.pose_mean),
        ("pose_std", d, &mut meta.pose_std),
        ("control_mean", c, &mut meta.control_mean),
        ("control_std", c, &mut meta.control_std),
    ] {
        let v = get(key)?;
        if v.len() != len {
            bail!(
                "{}: {key} has {} values, the model needs {len}",
                path.display(),
                v.len()
            );
        }
        *slot = v;
    }
    meta.update_silence();
    Ok(())
}

/// Skeleton and pose names from a BVH: the GENEA joints in the reference's order (reverse
/// hierarchy order), which must match the model's pose dimension.
pub fn skeleton_from_bvh(
    bvh: &Bvh,
    pose_dim: usize,
    what: &str,
) -> Result<(SkeletonMeta, Vec<String>)> {
    let layout = PoseLayout::reference_order(bvh, &GENEA_JOINTS)
        .with_context(|| format!("{what}: skeleton"))?;
    if layout.dim() != pose_dim {
        bail!(
            "{what}: the skeleton's {} pose features do not match the model's {pose_dim}",
            layout.dim()
        );
    }
    let pose_joints = layout
        .joints
        .iter()
        .map(|&j| bvh.joints[j].name.clone())
        .collect();
    let meta = SkeletonMeta {
        hierarchy: bvh.hierarchy_text(),
        frame_time: 0.05,
        constant_frame: constant_frame(bvh).iter().map(|&v| v as f32).collect(),
        pose_joints,
    };
    Ok((meta, layout.feature_names()))
}

/// Reads the checkpoint and hparams and returns the blob bytes.
pub fn import_torch(checkpoint: &Path, opts: &ImportOptions) -> Result<Vec<u8>> {
    let hp = Hparams::from_file(&opts.hparams)?;
    let sd = load_state_dict(checkpoint)?;
    // Every weight of the model must be a number; found here, the state dict's own name
    // says which (later, folded into the flow, it would not).
    if let Some((name, _)) = sd
        .iter()
        .find(|(_, t)| t.data.iter().any(|v| !v.is_finite()))
    {
        bail!(
            "{}: tensor `{name}` holds NaN or infinity",
            checkpoint.display()
        );
    }
    let layout = TorchLayout {
        cell: match hp.network_model {
            NetworkModel::Lstm => CellType::Lstm,
            NetworkModel::Gru => CellType::Gru,
        },
        prior: match hp.distribution {
            Distribution::Normal => Prior::Normal,
            Distribution::StudentT { df } => Prior::StudentT { df: df as f32 },
        },
        seqlen: hp.seqlen,
        lookahead: hp.n_lookahead,
    };
    let get = |k: &str| sd.get(k).map(|t| (t.shape.clone(), &t.data[..]));
    let flow =
        flow_from_state_dict(&get, layout).with_context(|| format!("{}", checkpoint.display()))?;
    if flow.steps.len() != hp.k {
        bail!(
            "{}: checkpoint has {} flow steps, {} says K = {}",
            checkpoint.display(),
            flow.steps.len(),
            opts.hparams.display(),
            hp.k
        );
    }
    if flow.hidden != hp.hidden_channels {
        bail!(
            "{}: checkpoint has hidden size {}, {} says {}",
            checkpoint.display(),
            flow.hidden,
            opts.hparams.display(),
            hp.hidden_channels
        );
    }
    if !opts.sample_rate.is_multiple_of(hp.framerate) {
        bail!(
            "sample rate {} is not a multiple of the frame rate {}",
            opts.sample_rate,
            hp.framerate
        );
    }
    let mut meta = BlobMeta::stylegestures_default(
        opts.sample_rate,
        opts.pad,
        flow.pose_dim,
        flow.control_dim,
    );
    meta.fps = u16::try_from(hp.framerate)?;
    let mut notes = vec![format!(
        "imported from {}",
        checkpoint.file_name().unwrap_or_default().to_string_lossy()
    )];
    if let Some(style) = style_of_import(flow.control_dim, meta.n_mels as usize) {
        meta.style = Some(style);
        notes.push(
            "control has a style value after the mel bands (which style is not recorded in the checkpoint): synth --style VALUE"
                .into(),
        );
    }
    match &opts.scalers {
        Some(p) => read_scalers(p, &mut meta)?,
        None => notes.push(
            "identity scalers (no --scalers given): control must be pre-standardised for exact use"
                .into(),
        ),
    }
    let bvh = match &opts.skeleton {
        SkeletonChoice::None => None,
        SkeletonChoice::Bundled => Some((
            Bvh::parse(GENEA_SKELETON_BVH)?,
            "bundled skeleton".to_string(),
        )),
        SkeletonChoice::File(p) => Some((Bvh::from_file(p)?, p.display().to_string())),
    };
    if let Some((bvh, what)) = bvh {
        let (sk, names) = skeleton_from_bvh(&bvh, flow.pose_dim, &what)?;
        meta.pose_names = names;
        meta.skeleton = Some(sk);
    }
    if !opts.notes.is_empty() {
        notes.push(opts.notes.clone());
    }
    meta.notes = notes.join("; ");
    build_blob(&flow, &meta, opts.quant)
}

/// An original checkpoint with one control feature more than the mel bands is a style model
/// (StyleGestures' MG-H/V/R runs, C = 28): its last control feature is the style value.
/// Which style, and its training quantiles, the checkpoint does not say.
pub fn style_of_import(
    control_dim: usize,
    n_mels: usize,
) -> Option<stylegestures_weights::StyleChannel> {
    (control_dim == n_mels + 1).then_some(stylegestures_weights::StyleChannel {
        kind: stylegestures_weights::StyleKind::Unknown,
        quantiles: None,
    })
}

#[cfg(test)]
mod tests {
    use super::style_of_import;

    #[test]
    fn one_control_feature_beyond_the_bands_is_a_style_value() {
        assert!(style_of_import(27, 27).is_none());
        let s = style_of_import(28, 27).unwrap();
        assert_eq!(s.kind, stylegestures_weights::StyleKind::Unknown);
        assert!(s.quantiles.is_none());
        assert!(
            style_of_import(30, 27).is_none(),
            "other extra features are not a style"
        );
    }
}
