//! Live synthesis: raw PCM (s16le mono at the model's rate) in, one pose out per 50 ms as soon
//! as it is made, each written and flushed at once: JSON lines, or BVH motion lines after the
//! skeleton.

use crate::flow::to_bvh::MotionWriter;
use anyhow::{bail, Context, Result};
use std::io::{Read, Write};
use stylegestures_runtime::Model;

/// How each pose is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamFormat {
    /// `{"frame": N, "time": S, "channels": [...]}` per line, the BVH channels in file order.
    Jsonl,
    /// The HIERARCHY, `MOTION` and `Frame Time:`, then one motion line per frame (no
    /// `Frames:` line: the count is not known until the input ends).
    Bvh,
}

/// The time from a sample entering to the pose of its frame leaving, in seconds: the
/// model's lookahead (it poses a frame only once it has heard that much of what follows),
/// half the FFT window (the front end's frames are centred), and up to one hop of input.
pub fn latency_s(model: &Model<'_>) -> f64 {
    let mel = model.mel_config();
    let rate = mel.sample_rate as f64;
    let lookahead = model.sizes().lookahead as f64 * mel.hop as f64 / rate;
    lookahead + (mel.n_fft / 2) as f64 / rate + mel.hop as f64 / rate
}

/// [`latency_s`] in milliseconds, to 0.1 ms (for reports).
pub fn latency_ms(model: &Model<'_>) -> f64 {
    (latency_s(model) * 10_000.0).round() / 10.0
}

/// Streams `input` to `output` until the input ends, then finishes (the padded tail).
/// Returns the number of poses written. A write error (the reader went away) is returned as
/// it is, so the caller can tell a closed pipe from a failure.
pub fn stream(
    model: &Model<'_>,
    mut input: impl Read,
    output: &mut impl Write,
    format: StreamFormat,
    seed: u64,
    temperature: f32,
    style: Option<&crate::flow::synthesis::StyleInput>,
) -> Result<u64> {
    if let Some(crate::flow::synthesis::StyleInput::Curve(_)) = style {
        anyhow::bail!("a stream takes a style value or quantile, not a curve");
    }
    let mut writer = MotionWriter::new(model)?;
    let cols = writer.template.file_columns();
    let frame_time = 1.0 / model.blob().features.fps as f64;
    if format == StreamFormat::Bvh {
        write!(
            output,
            "{}MOTION\nFrame Time: {frame_time}\n",
            writer.template.hierarchy_text()
        )?;
        output.flush()?;
    }
    let hop = model.mel_config().hop;
    let mut written = 0u64;
    crate::flow::synthesis::with_synthesizer(model, seed, temperature, |synth| {
        if let Some(s) = style {
            crate::flow::synthesis::set_constant_style(synth, s)?;
        }
        let mut bytes = vec![0u8; 2 * hop];
        let mut have = 0usize;
        let mut pcm: Vec<f32> = Vec::with_capacity(hop);
        let mut features: Vec<f64> = Vec::new();
        let mut index: Vec<u64> = Vec::new();
        let mut emit =
            |features: &mut Vec<f64>, index: &mut Vec<u64>, output: &mut dyn Write| -> Result<()> {
                if index.is_empty() {
                    return Ok(());
                }
                let motion = writer.motion(features)?;
                for (f, &i) in index.iter().enumerate() {
                    let values: Vec<f64> = motion.file_row(f, &cols).collect();
                    match format {
                        StreamFormat::Jsonl => {
                            // Written by hand to keep the keys in this order.
                            let channels = serde_json::to_string(&values)?;
                            let time = i as f64 * frame_time;
                            writeln!(
                                output,
                                "{{\"frame\":{i},\"time\":{time},\"channels\":{channels}}}"
                            )?;
                        }
                        StreamFormat::Bvh => {
                            let line: Vec<String> = values.iter().map(|v| v.to_string()).collect();
                            writeln!(output, "{}", line.join(" "))?;
                        }
                    }
                }
                output.flush()?;
                written += index.len() as u64;
                features.clear();
                index.clear();
                Ok(())
            };
        loop {
            let n = match input.read(&mut bytes[have..]) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e).context("reading PCM from stdin"),
            };
            have += n;
            // Whole samples only; an odd byte waits for its partner.
            let whole = have / 2 * 2;
            pcm.clear();
            pcm.extend(
                bytes[..whole]
                    .chunks_exact(2)
                    .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32 / 32768.0),
            );
            bytes.copy_within(whole..have, 0);
            have -= whole;
            synth
                .push_pcm(&pcm, &mut |p| {
                    features.extend(p.features.iter().map(|&v| v as f64));
                    index.push(p.index);
                })
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            emit(&mut features, &mut index, output)?;
        }
        if have != 0 {
            bail!("the input ended inside a sample (an odd number of bytes; s16le has two per sample)");
        }
        synth
            .finish(&mut |p| {
                features.extend(p.features.iter().map(|&v| v as f64));
                index.push(p.index);
            })
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        emit(&mut features, &mut index, output)
    })?;
    Ok(written)
}
