//! The training model's synthesis path against fixture B: the reference weights loaded into
//! the burn model, exported from it (to_params -> fold -> blob) and sampled frame by frame
//! with the reference's latents reproduce the reference poses.

#[path = "../../tests/common/mod.rs"]
mod common;
use common::*;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::flow::synthesis::{model, synth_control};
use stylegestures::import::load_state_dict;
use stylegestures::import::state_dict::{flow_from_state_dict, TorchLayout};
use stylegestures_train::train::{model::TrainFlow, run::device};
use stylegestures_weights::{CellType, PadMode, Prior};

#[test]
fn trained_model_export_reproduces_fixture_b() {
    for (name, cell) in [("small_lstm", CellType::Lstm), ("small_gru", CellType::Gru)] {
        let sd = load_state_dict(&model_dir(name).join("state_dict.pth")).unwrap();
        let get = |k: &str| sd.get(k).map(|t| (t.shape.clone(), &t.data[..]));
        let layout = TorchLayout {
            cell,
            prior: Prior::Normal,
            seqlen: 5,
            lookahead: 20,
        };
        let params = flow_from_state_dict(&get, layout).unwrap();
        let trained = TrainFlow::from_params(&params, &device().autodiff()).to_params();
        let meta = BlobMeta::stylegestures_default(16000, PadMode::Reflect, 45, 27);
        let blob = build_blob(&trained, &meta, Quant::F32).unwrap();
        let m = model(&blob).unwrap();
        let fx = npz(name, "fixture_b_reverse.npz");
        for b in 0..2 {
            let poses =
                synth_control(&m, &control_item(&fx, b), Some(&z_item(&fx, b)), 0, 1.0).unwrap();
            let err = max_abs_diff(&poses.standardised[5 * 45..], &sampled_item(&fx, b));
            assert!(err <= 1e-4, "{name} item {b}: {err}");
        }
    }
}
