//! A human-readable (or JSON) description of a weight blob.

use serde_json::json;
use stylegestures_runtime::Model;
use stylegestures_weights::{CellType, DType, PadMode, Prior};

fn dtype_name(d: DType) -> &'static str {
    match d {
        DType::F32 => "f32",
        DType::F16 => "f16",
        DType::I8 => "int8",
    }
}

/// How the int8 matrices are stored: row-major (13-bit activations), interleaved per four
/// rows (8-bit activations; format 7 exports of matrices wider than 256 columns), or both;
/// `null` for a float model.
fn int8_layout(b: &stylegestures_weights::Blob<'_>) -> serde_json::Value {
    use stylegestures_weights::TensorData;
    let (mut rows, mut interleaved) = (0, 0);
    for st in b.steps.iter() {
        for t in st.matrices() {
            match t.data {
                TensorData::I8 { .. } => rows += 1,
                TensorData::I8Rows4 { .. } => interleaved += 1,
                _ => {}
            }
        }
    }
    match (rows, interleaved) {
        (0, 0) => serde_json::Value::Null,
        (_, 0) => json!("row-major, 13-bit activations"),
        (0, _) => json!("interleaved per 4 rows, 8-bit activations"),
        (r, i) => json!(format!(
            "mixed: {i} interleaved per 4 rows (8-bit activations), {r} row-major (13-bit activations)"
        )),
    }
}

/// Every fact `inspect` shows, as JSON.
pub fn describe(model: &Model<'_>) -> serde_json::Value {
    let b = model.blob();
    let d = &b.dims;
    let f = &b.features;
    let s = model.sizes();
    let quant = b
        .steps
        .first()
        .and_then(|st| st.layers.first())
        .map(|l| dtype_name(l.w_ih.dtype()));
    let identity = |m: &stylegestures_weights::Tensor<'_>,
                    sd: &stylegestures_weights::Tensor<'_>| {
        (0..m.rows as usize).all(|i| m.get(i) == Some(0.0) && sd.get(i) == Some(1.0))
    };
    json!({
        "format_version": b.version,
        "aligned_payloads": b.version >= stylegestures_weights::ALIGNED_SINCE_VERSION,
        "pose_dim": d.pose_dim,
        "control_dim": d.control_dim,
        "seqlen": d.seqlen,
        "lookahead": d.lookahead,
        "algorithmic_latency_ms": crate::flow::stream::latency_ms(model),
        "flow_steps": d.flow_steps,
        "hidden": d.hidden,
        "layers": d.layers,
        "cell": match d.cell { CellType::Lstm => "LSTM", CellType::Gru => "GRU" },
        "prior": match d.prior { Prior::Normal => "normal".to_string(), Prior::StudentT { df } => format!("student-t (df {df})") },
        "cond_dim": s.cond,
        "weights": quant,
        "int8_layout": int8_layout(b),
        "weights_bytes": model.weight_bytes(),
        "arena_bytes": model.arena_len() * 4,
        // The shortest decimal of the stored f32 (0.7, not 0.699999988 as f64).
        "default_temperature": model.default_temperature().to_string().parse::<f64>().unwrap_or(f64::NAN),
        "start_pose": if b.start_pose.is_some() {
            "recorded (the training data's rest pose: the first frames and the past poses start there)"
        } else {
            "none (the mean pose, as the reference code starts)"
        },
        "coupling_scale": match b.coupling {
            stylegestures_weights::CouplingScale::Sigmoid => "sigmoid(h + 2) + 1e-6 (the reference's)".to_string(),
            stylegestures_weights::CouplingScale::Exp { bound } => format!("exp({bound} tanh(h / {bound}))"),
        },
        "style": b.style.map(|st| json!({
            "kind": crate::motion::style::Style::from_kind(st.kind)
                .map_or("unknown (imported)", crate::motion::style::Style::name),
            "quantiles": st.quantiles.map(|q| q.to_vec()),
        })),
        "body": match b.root {
            None => json!({"kind": "upper (hip-centric: the root's position fixed)"}),
            Some(r) => json!({
                "kind": "full (the root travels: synth integrates its velocity)",
                "root_joint": b.skeleton.as_ref().and_then(|sk| sk.pose_joints.split('\n').nth(r.joint as usize)),
                "offset_features": r.offset,
                "velocity_features": r.velocity,
            }),
        },
        "features": {
            "fps": f.fps,
            "sample_rate": f.sample_rate,
            "n_fft": f.n_fft,
            "hop": f.hop,
            "n_mels": f.n_mels,
            "fmin": f.fmin,
            "fmax": f.fmax,
            "pad": match f.pad { PadMode::Constant => "constant", PadMode::Reflect => "reflect" },
            "power_floor": f.power_floor,
        },
        "pose_scalers_identity": identity(&b.scalers.pose_mean, &b.scalers.pose_std),
        "control_scalers_identity": identity(&b.scalers.control_mean, &b.scalers.control_std),
        "skeleton": b.skeleton.as_ref().map(|sk| json!({
            "pose_joints": sk.pose_joints.split('\n').collect::<Vec<_>>(),
            "channels": sk.constant_frame.rows,
            "frame_time": sk.frame_time,
        })),
        "notes": b.notes,
    })
}

/// The text `inspect` prints.
pub fn describe_text(model: &Model<'_>) -> String {
    let v = describe(model);
    let mut out = String::new();
    let line = |out: &mut String, k: &str, val: &serde_json::Value| {
        let s = match val {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        out.push_str(&format!("{k:<24} {s}\n"));
    };
    for k in [
        "format_version",
        "aligned_payloads",
        "pose_dim",
        "control_dim",
        "seqlen",
        "lookahead",
        "algorithmic_latency_ms",
        "flow_steps",
        "hidden",
        "layers",
        "cell",
        "prior",
        "cond_dim",
        "weights",
        "int8_layout",
        "weights_bytes",
        "arena_bytes",
        "default_temperature",
        "coupling_scale",
        "start_pose",
    ] {
        line(&mut out, k, &v[k]);
    }
    let style = &v["style"];
    let style_text = if style.is_null() {
        "none (synth --style needs a model trained with one)".to_string()
    } else {
        let q = |i: usize| style["quantiles"][i].as_f64();
        match (q(3), q(10), q(17)) {
            (Some(a), Some(b), Some(c)) => format!(
                "{}, training values at 15% {a:.4}, 50% {b:.4}, 85% {c:.4} (synth --style 0.85q)",
                style["kind"].as_str().unwrap_or("?")
            ),
            _ => format!(
                "{}, no training quantiles recorded (synth --style VALUE)",
                style["kind"].as_str().unwrap_or("?")
            ),
        }
    };
    out.push_str(&format!("{:<24} {style_text}\n", "style"));
    let body = &v["body"];
    let body_text = match body["root_joint"].as_str() {
        Some(root) => format!(
            "{}; root {root}: offset at pose features {}..+3, velocity (dx, dz, dyaw) at {}..+3",
            body["kind"].as_str().unwrap_or("?"),
            body["offset_features"],
            body["velocity_features"]
        ),
        None => body["kind"].as_str().unwrap_or("?").to_string(),
    };
    out.push_str(&format!("{:<24} {body_text}\n", "body"));
    for (k, val) in v["features"].as_object().into_iter().flatten() {
        line(&mut out, &format!("features.{k}"), val);
    }
    if v["pose_scalers_identity"] == true || v["control_scalers_identity"] == true {
        out.push_str("scalers                  IDENTITY (no training statistics were given): inputs must already be standardised\n");
    } else {
        out.push_str("scalers                  from training data\n");
    }
    match &v["skeleton"] {
        serde_json::Value::Null => {
            out.push_str("skeleton                 none (synth can only write raw features)\n")
        }
        sk => out.push_str(&format!(
            "skeleton                 {} channels, pose joints: {}\n",
            sk["channels"],
            sk["pose_joints"]
                .as_array()
                .map(|a| a
                    .iter()
                    .filter_map(|j| j.as_str())
                    .collect::<Vec<_>>()
                    .join(" "))
                .unwrap_or_default()
        )),
    }
    if let Some(n) = v["notes"].as_str().filter(|n| !n.is_empty()) {
        out.push_str(&format!("notes                    {n}\n"));
    }
    out
}
