//! Style control (StyleGestures' MG-H, MG-V, MG-R): the features on constructed motion of
//! known hand positions, the 4 s moving mean, the quantiles, and a style channel in the blob
//! and the runtime (set by value, by quantile, per frame; refused without a style channel).

mod common;
use common::*;
use stylegestures::flow::bench::{random_flow_with_control, Preset};
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::flow::synthesis::{self, StyleInput};
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::style::{quantiles, smooth, style_feature, Style};

/// Hips (position channels, x = `x(frame)`), RightHand at (-10, 50, 0) and LeftHand at
/// (10, 40, 0) from it, no rotation.
fn hands(frames: usize, x: impl Fn(usize) -> f64) -> Bvh {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n \
         JOINT RightHand\n {\n  OFFSET -10 50 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
         End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n JOINT LeftHand\n {\n  OFFSET 10 40 0\n  \
         CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n}\n",
    );
    s.push_str(&format!("MOTION\nFrames: {frames}\nFrame Time: 0.05\n"));
    for f in 0..frames {
        s.push_str(&format!("{} 0 0 0 0 0 0 0 0\n", x(f)));
    }
    Bvh::parse(&s).unwrap()
}

#[test]
fn features_of_hands_at_known_places() {
    let still = hands(200, |_| 0.0);
    let h = style_feature(&still, Style::Height).unwrap();
    assert!(
        h.iter().all(|&v| (v - 50.0).abs() < 1e-9),
        "the right hand's height"
    );
    let r = style_feature(&still, Style::Radius).unwrap();
    assert!(
        r.iter().all(|&v| (v - 20.0).abs() < 1e-9),
        "10 + 10 from the vertical axis"
    );
    // Moving 0.7 units per frame: each hand's displacement is 0.7 (frame 0 has none and is
    // left out of the mean), summed over both hands.
    let moving = hands(200, |f| 0.7 * f as f64);
    let v = style_feature(&moving, Style::Velocity).unwrap();
    assert!(v.iter().all(|&x| (x - 1.4).abs() < 1e-9), "{:?}", &v[..3]);
    // A skeleton without hands says which joint it needs.
    let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.05\n0 0 0\n";
    let e = style_feature(&Bvh::parse(text).unwrap(), Style::Height).unwrap_err();
    assert!(e.to_string().contains("RightHand"), "{e}");
}

#[test]
fn the_moving_mean_is_centred_shrinks_at_the_edges_and_skips_nan() {
    // A step from 0 to 1 at frame 10, window 5: frames 8..=11 see part of it.
    let x: Vec<f64> = (0..20).map(|i| if i < 10 { 0.0 } else { 1.0 }).collect();
    let m = smooth(&x, 5);
    assert_eq!(&m[7..13], &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
    // At the edges the window shrinks: frame 0 averages frames 0..=2.
    let ramp: Vec<f64> = (0..10).map(f64::from).collect();
    let m = smooth(&ramp, 5);
    assert_eq!((m[0], m[1], m[9]), (1.0, 1.5, 8.0));
    // NaNs are left out of each mean.
    let m = smooth(&[f64::NAN, 2.0, 4.0], 3);
    assert_eq!(m, vec![2.0, 3.0, 3.0]);
    assert!(smooth(&[f64::NAN], 3)[0].is_nan());
}

#[test]
fn quantiles_are_numpys_linear_ones() {
    // 0..=100: the k-th 5% quantile is 5k.
    let q = quantiles((0..=100).map(f64::from)).unwrap();
    for (k, v) in q.iter().enumerate() {
        assert_eq!(*v, 5.0 * k as f32);
    }
    // Two values: linear between them; NaNs ignored.
    let q = quantiles([1.0, f64::NAN, 3.0].into_iter()).unwrap();
    assert_eq!((q[0], q[10], q[20]), (1.0, 2.0, 3.0));
    assert!(quantiles([f64::NAN].into_iter()).is_none());
}

/// A random small model with a height style channel (28 control features) and known
/// quantiles 100, 102, ..., 140.
fn style_blob() -> Vec<u8> {
    let flow = random_flow_with_control(Preset::Small, 28, 11);
    let mut meta =
        BlobMeta::stylegestures_default(16000, stylegestures_weights::PadMode::Constant, 45, 28);
    // The style channel standardised as (value - 120) / 10.
    meta.control_mean[27] = 120.0;
    meta.control_std[27] = 10.0;
    let skeleton = Bvh::parse(stylegestures::import::to_blob::GENEA_SKELETON_BVH).unwrap();
    let (sk, names) =
        stylegestures::import::to_blob::skeleton_from_bvh(&skeleton, 45, "GENEA").unwrap();
    meta.skeleton = Some(sk);
    meta.pose_names = names;
    meta.style = Some(stylegestures_weights::StyleChannel {
        kind: stylegestures_weights::StyleKind::Height,
        quantiles: Some(std::array::from_fn(|k| 100.0 + 2.0 * k as f32)),
    });
    build_blob(&flow, &meta, Quant::F32).unwrap()
}

#[test]
fn a_style_channel_steers_synthesis_and_quantiles_interpolate() {
    let bytes = style_blob();
    let m = synthesis::model(&bytes).unwrap();
    assert_eq!(
        m.style().unwrap().kind,
        stylegestures_weights::StyleKind::Height
    );
    let audio = stylegestures::audio::read_wav(&root().join("examples/speech.wav")).unwrap();
    let run = |s: Option<StyleInput>| {
        synthesis::synth_audio_progress(&m, &audio, 3, 1.0, s.as_ref(), &mut |_, _| {})
            .unwrap()
            .features
    };
    let (low, high) = (
        run(Some(StyleInput::Value(100.0))),
        run(Some(StyleInput::Value(140.0))),
    );
    assert_ne!(low, high, "the style value reaches the flow");
    // The training mean (standardised 0) is the default.
    assert_eq!(run(None), run(Some(StyleInput::Value(120.0))));
    // Quantile 0.5 is the recorded median; 0.525 lies halfway between the 50% and 55% values.
    assert_eq!(
        run(Some(StyleInput::Quantile(0.5))),
        run(Some(StyleInput::Value(120.0)))
    );
    assert_eq!(
        run(Some(StyleInput::Quantile(0.525))),
        run(Some(StyleInput::Value(121.0)))
    );
    assert_eq!(run(Some(StyleInput::Quantile(1.0))), high);
    // A constant curve is the constant value.
    let frames = low.len() / 45;
    assert_eq!(run(Some(StyleInput::Curve(vec![140.0; frames]))), high);
    // A curve of the wrong length is refused, saying so.
    let e = synthesis::synth_audio_progress(
        &m,
        &audio,
        3,
        1.0,
        Some(&StyleInput::Curve(vec![1.0; 3])),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains(&format!("3 values; the speech makes {frames} frames")),
        "{e}"
    );
}

#[test]
fn the_cli_steers_shows_and_refuses_style() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("style.sgw");
    std::fs::write(&model, style_blob()).unwrap();
    let text = run_ok(exe().arg("inspect").arg(&model));
    assert!(
        text.contains("style                    height, training values at 15% 106.0000, 50% 120.0000, 85% 134.0000"),
        "{text}"
    );
    let speech = root().join("examples/speech.wav");
    // `synth` of the style model with `extra` arguments, writing `out`.
    let synth_cmd = |extra: &[&str], out: &std::path::Path| {
        let mut c = exe();
        c.arg("synth")
            .arg(&speech)
            .arg("--model")
            .arg(&model)
            .arg("-o")
            .arg(out)
            .args(extra);
        c
    };
    let synth = |extra: &[&str], out: &str| {
        let p = dir.path().join(out);
        run_ok(&mut synth_cmd(extra, &p));
        std::fs::read_to_string(p).unwrap()
    };
    let (a, b) = (
        synth(&["--style", "0.15q"], "a.bvh"),
        synth(&["--style", "0.85q"], "b.bvh"),
    );
    assert_ne!(a, b);
    assert_eq!(
        b,
        synth(&["--style", "134"], "c.bvh"),
        "0.85q is the recorded 85% value"
    );
    // A per-frame curve from .npy.
    let frames = stylegestures::motion::bvh::Bvh::parse(&a).unwrap().frames();
    let curve = dir.path().join("curve.npy");
    stylegestures::io::npy::write_npy(&curve, &[frames], &vec![134.0; frames]).unwrap();
    assert_eq!(
        b,
        synth(&["--style-curve", curve.to_str().unwrap()], "d.bvh")
    );
    let synth_fails =
        |extra: &[&str], out: &std::path::Path| synth_cmd(extra, out).output().unwrap();
    // A curve of the wrong shape, or holding NaN, is refused naming the file.
    let wide = dir.path().join("wide.npy");
    stylegestures::io::npy::write_npy(&wide, &[frames, 2], &vec![1.0; 2 * frames]).unwrap();
    let nan = dir.path().join("nan.npy");
    let mut values = vec![134.0; frames];
    values[3] = f32::NAN;
    stylegestures::io::npy::write_npy(&nan, &[frames], &values).unwrap();
    for (bad, says) in [(&wide, "N or N x 1"), (&nan, "NaN")] {
        let r = synth_fails(
            &["--style-curve", bad.to_str().unwrap()],
            &dir.path().join("x.bvh"),
        );
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success()
                && err.contains(bad.file_name().unwrap().to_str().unwrap())
                && err.contains(says),
            "{err}"
        );
    }
    // The bundled model has no style channel: a clear error, no output.
    let out = dir.path().join("none.bvh");
    let r = exe()
        .arg("synth")
        .arg(&speech)
        .arg("-o")
        .arg(&out)
        .args(["--style", "0.5q"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && err.contains("has no style channel"),
        "{err}"
    );
    assert!(!out.exists());
    // A quantile out of range or a word is refused by the parser.
    for bad in ["1.5q", "tall"] {
        let r = synth_fails(&["--style", bad], &out);
        assert!(!r.status.success(), "{bad}");
    }
}

#[test]
fn the_blob_refuses_a_style_channel_that_does_not_fit() {
    let height = |quantiles| stylegestures_weights::StyleChannel {
        kind: stylegestures_weights::StyleKind::Height,
        quantiles,
    };
    // 27 control features are the mel bands alone: no room for a style value.
    let flow = random_flow_with_control(Preset::Small, 27, 1);
    let mut meta =
        BlobMeta::stylegestures_default(16000, stylegestures_weights::PadMode::Constant, 45, 27);
    meta.style = Some(height(None));
    let e = build_blob(&flow, &meta, Quant::F32)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("style channel needs control_dim = n_mels + 1"),
        "{e}"
    );
    // Quantiles must not decrease.
    let flow = random_flow_with_control(Preset::Small, 28, 1);
    let mut meta =
        BlobMeta::stylegestures_default(16000, stylegestures_weights::PadMode::Constant, 45, 28);
    meta.style = Some(height(Some(std::array::from_fn(|k| 20.0 - k as f32))));
    let e = build_blob(&flow, &meta, Quant::F32)
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-decreasing"), "{e}");
    // Without quantiles (an imported model) the value works, a quantile says what to do.
    meta.style = Some(height(None));
    let bytes = build_blob(&flow, &meta, Quant::F32).unwrap();
    let m = synthesis::model(&bytes).unwrap();
    let audio = stylegestures::audio::read_wav(&root().join("examples/speech.wav")).unwrap();
    let r = synthesis::synth_audio_progress(
        &m,
        &audio,
        0,
        1.0,
        Some(&StyleInput::Quantile(0.5)),
        &mut |_, _| {},
    );
    assert!(r
        .unwrap_err()
        .to_string()
        .contains("no style quantiles: give a style value"));
    assert!(synthesis::synth_audio_progress(
        &m,
        &audio,
        0,
        1.0,
        Some(&StyleInput::Value(3.0)),
        &mut |_, _| {}
    )
    .is_ok());
}

#[test]
fn style_response_measures_the_style_at_three_quantiles() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("style.sgw");
    std::fs::write(&model, style_blob()).unwrap();
    let speech = root().join("examples/speech.wav");
    let json = run_ok(
        exe()
            .arg("evaluate")
            .arg("--model")
            .arg(&model)
            .arg("--wav")
            .arg(&speech)
            .args(["--seeds", "2", "--style-response", "--json"]),
    );
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2, "one row per file and seed");
    for r in rows {
        // The blob's table is 100, 102, ..., 140: 15% -> 106, 50% -> 120, 85% -> 134.
        let t: Vec<f64> = r["training"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(t, vec![106.0, 120.0, 134.0]);
        let g: Vec<f64> = r["generated"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(g.iter().all(|x| x.is_finite()));
        let response = r["response"].as_f64().unwrap();
        assert!((response - (g[2] - g[0]) / 28.0).abs() < 1e-9);
        assert_eq!(r["ordered"].as_bool().unwrap(), g[0] < g[1] && g[1] < g[2]);
    }
    // Without a style channel it says so.
    let out = exe()
        .arg("evaluate")
        .arg("--wav")
        .arg(&speech)
        .arg("--style-response")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("has no style channel"));
}
