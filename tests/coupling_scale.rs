//! Both coupling scales (the reference's sigmoid and the exp extension): synthesis is the
//! exact inverse of the f64 forward direction, and the blob records which one a model uses.

mod common;
use common::*;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::flow::params::FlowParams;
use stylegestures::flow::synthesis::{model, synth_control};
use stylegestures::import::load_state_dict;
use stylegestures::import::state_dict::{flow_from_state_dict, TorchLayout};
use stylegestures_weights::{Blob, CellType, CouplingScale, PadMode, Prior};

/// A fixture's flow as the original code saved it (its sigmoid coupling scale).
fn fixture_flow(name: &str, cell: CellType) -> FlowParams {
    let sd = load_state_dict(&model_dir(name).join("state_dict.pth")).unwrap();
    let get = |k: &str| sd.get(k).map(|t| (t.shape.clone(), &t.data[..]));
    let layout = TorchLayout {
        cell,
        prior: Prior::Normal,
        seqlen: 5,
        lookahead: 20,
    };
    flow_from_state_dict(&get, layout).unwrap()
}

/// Synthesises fixture B item 0 with its latents, rebuilds each generated frame's
/// conditioning from the control frames and the poses, runs the f64 forward direction and
/// returns the largest difference between the latents given and the latents recovered.
fn round_trip_error(coupling: CouplingScale) -> f64 {
    let mut params = fixture_flow("small_lstm", CellType::Lstm);
    params.coupling = coupling;
    let meta = BlobMeta::stylegestures_default(16000, PadMode::Reflect, 45, 27);
    let blob = build_blob(&params, &meta, Quant::F32).unwrap();
    assert_eq!(
        Blob::from_bytes(&blob).unwrap().coupling,
        coupling,
        "recorded"
    );
    let m = model(&blob).unwrap();
    let s = *m.sizes();
    let fx = npz("small_lstm", "fixture_b_reverse.npz");
    let (control, z) = (control_item(&fx, 0), z_item(&fx, 0));
    let poses = synth_control(&m, &control, Some(&z), 0, 1.0).unwrap();
    let (d, c, l, f) = (s.pose, s.control, s.seqlen, s.lookahead);
    let generated = poses.frames() - l;
    let nc = s.cond;
    // [B = 1, D, T] and [1, cond, T]; cond = [past L poses, oldest first | control i-L..=i+F].
    let (mut x, mut cond) = (vec![0f32; d * generated], vec![0f32; nc * generated]);
    for g in 0..generated {
        let i = l + g;
        for k in 0..d {
            x[k * generated + g] = poses.standardised[i * d + k];
        }
        let mut col: Vec<f32> = poses.standardised[(i - l) * d..i * d].to_vec();
        col.extend_from_slice(&control.data[(i - l) * c..(i + f + 1) * c]);
        assert_eq!(col.len(), nc);
        for (k, v) in col.into_iter().enumerate() {
            cond[k * generated + g] = v;
        }
    }
    let (back, _) = stylegestures::flow::likelihood::forward(&m, &x, &cond, 1, generated)
        .unwrap()
        .remove(0);
    let mut worst = 0f64;
    assert_eq!(back.len(), generated);
    assert!(
        z.data.len() >= generated * d,
        "a latent per generated value"
    );
    for (row, want) in back.iter().zip(z.data.chunks(d)) {
        for (&got, &want) in row.iter().zip(want) {
            worst = worst.max((got - want as f64).abs());
        }
    }
    worst
}

#[test]
fn synthesis_inverts_the_forward_direction_for_both_scales() {
    // f32 synthesis against the f64 forward direction, over 30 autoregressive frames: the
    // conformance budget (1e-4) in latent units.
    for coupling in [CouplingScale::Sigmoid, CouplingScale::Exp { bound: 2.0 }] {
        let e = round_trip_error(coupling);
        eprintln!("{coupling:?}: latents recovered within {e:.2e}");
        assert!(e <= 1e-4, "{coupling:?}: {e}");
    }
}

#[test]
fn the_exp_scale_needs_format_2_and_a_sane_bound() {
    let mut params = fixture_flow("small_gru", CellType::Gru);
    let meta = BlobMeta::stylegestures_default(16000, PadMode::Reflect, 45, 27);
    for bad in [0.0, -1.0, 11.0, f32::NAN] {
        params.coupling = CouplingScale::Exp { bound: bad };
        assert!(
            build_blob(&params, &meta, Quant::Int8).is_err(),
            "bound {bad}"
        );
    }
    params.coupling = CouplingScale::Exp { bound: 3.0 };
    let blob = build_blob(&params, &meta, Quant::Int8).unwrap();
    let mut decoded = Blob::from_bytes(&blob).unwrap();
    decoded.version = 1;
    assert!(decoded.to_vec().is_err(), "version 1 has no place for it");
}
