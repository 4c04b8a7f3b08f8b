//! Any byte string through the PyTorch checkpoint reader (zip + pickle) and on into the
//! state-dict-to-flow mapping and the blob export: errors, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::import::torch::load_state_dict_from_bytes;
use stylegestures::import::state_dict::{flow_from_state_dict, TorchLayout};
use stylegestures_weights::{CellType, PadMode, Prior};

fuzz_target!(|data: &[u8]| {
    // The pickle parser on its own, too (the zip layer hides most of it from the fuzzer).
    let _ = stylegestures::import::pickle::parse(data);
    let Ok(sd) = load_state_dict_from_bytes(data) else {
        return;
    };
    let get = |k: &str| sd.get(k).map(|t| (t.shape.clone(), &t.data[..]));
    for cell in [CellType::Lstm, CellType::Gru] {
        let layout = TorchLayout {
            cell,
            prior: Prior::Normal,
            seqlen: 5,
            lookahead: 20,
        };
        if let Ok(flow) = flow_from_state_dict(&get, layout) {
            let meta = BlobMeta::stylegestures_default(
                16000,
                PadMode::Constant,
                flow.pose_dim,
                flow.control_dim,
            );
            let _ = build_blob(&flow, &meta, Quant::Int8);
        }
    }
});
