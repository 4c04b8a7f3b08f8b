//! Does a style model follow its style control? `evaluate --style-response`: synthesise
//! speech at low, middle and high quantiles of the training values, measure the same style
//! feature on the generated motion (hip-centric, as training computes it), and compare the
//! change with the data's own spread between those quantiles.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::Serialize;
use stylegestures_runtime::Model;

use crate::flow::synthesis::{synth_audio_progress, StyleInput};
use crate::flow::to_bvh::poses_to_motion;
use crate::motion::pose::hip_centric;
use crate::motion::style::{style_feature, Style};

/// The quantiles synthesised, as the reference's style experiments (15%, 50%, 85%).
pub const QUANTILES: [f32; 3] = [0.15, 0.5, 0.85];

/// One speech file and seed: the generated motion's mean style feature at each of
/// [`QUANTILES`].
#[derive(Debug, Clone, Serialize)]
pub struct StyleResponse {
    pub wav: PathBuf,
    pub seed: u64,
    pub generated: [f64; 3],
    /// The training values at the same quantiles (from the blob).
    pub training: [f64; 3],
    /// (generated at 85% - at 15%) / (training 85% - 15%): 1 follows the control fully.
    pub response: f64,
    /// generated at 15% < 50% < 85%.
    pub ordered: bool,
}

/// [`StyleResponse`] for every file and seed.
pub fn style_response(
    model: &Model<'_>,
    wavs: &[PathBuf],
    seeds: &[u64],
    temperature: f32,
) -> Result<Vec<StyleResponse>> {
    let Some(channel) = model.style() else {
        bail!("--style-response: the model has no style channel");
    };
    let (Some(style), Some(_)) = (Style::from_kind(channel.kind), channel.quantiles) else {
        bail!("--style-response: the model does not record which style or its quantiles");
    };
    let training = QUANTILES.map(|q| channel.value_at_quantile(q).map_or(f64::NAN, f64::from));
    let mut out = Vec::new();
    for wav in wavs {
        let audio = crate::audio::read_wav(wav)?;
        for &seed in seeds {
            let mut generated = [0.0; 3];
            for (g, &q) in generated.iter_mut().zip(&QUANTILES) {
                *g = mean_feature(model, &audio, seed, temperature, q, style)
                    .with_context(|| format!("{}", wav.display()))?;
            }
            let spread = training[2] - training[0];
            out.push(StyleResponse {
                wav: wav.clone(),
                seed,
                generated,
                training,
                response: if spread > 0.0 {
                    (generated[2] - generated[0]) / spread
                } else {
                    f64::NAN
                },
                ordered: generated[0] < generated[1] && generated[1] < generated[2],
            });
        }
    }
    Ok(out)
}

/// The mean of `style` over the motion synthesised at quantile `q`.
fn mean_feature(
    model: &Model<'_>,
    audio: &crate::audio::Audio,
    seed: u64,
    temperature: f32,
    q: f32,
    style: Style,
) -> Result<f64> {
    let poses = synth_audio_progress(
        model,
        audio,
        seed,
        temperature,
        Some(&StyleInput::Quantile(q)),
        &mut |_, _| {},
    )?;
    let mut motion = poses_to_motion(model, &poses)?;
    hip_centric(&mut motion);
    let f: Vec<f64> = style_feature(&motion, style)?
        .into_iter()
        .filter(|v| v.is_finite())
        .collect();
    if f.is_empty() {
        bail!("no frames to measure");
    }
    Ok(f.iter().sum::<f64>() / f.len() as f64)
}

/// One line per result, then the summary.
pub fn report_text(results: &[StyleResponse]) -> String {
    let mut s = String::new();
    for r in results {
        s.push_str(&format!(
            "{} seed {}: style at 15/50/85%: {:.3} {:.3} {:.3} (training {:.3} {:.3} {:.3}); response {:.2}{}\n",
            file_name(&r.wav),
            r.seed,
            r.generated[0],
            r.generated[1],
            r.generated[2],
            r.training[0],
            r.training[1],
            r.training[2],
            r.response,
            if r.ordered { "" } else { ", NOT in order" }
        ));
    }
    if !results.is_empty() {
        let mean = results.iter().map(|r| r.response).sum::<f64>() / results.len() as f64;
        let ordered = results.iter().filter(|r| r.ordered).count();
        s.push_str(&format!(
            "mean response {mean:.2} (1 = the generated motion moves as far as the data between its 15% and 85%); in order {ordered} of {}\n",
            results.len()
        ));
    }
    s
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
