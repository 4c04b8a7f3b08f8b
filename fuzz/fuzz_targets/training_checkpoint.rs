//! Any byte string through the training checkpoint reader (header, tensor lengths and
//! values, dimensions) and on into the blob export that `export` does: errors, never a panic.
//! A checkpoint that loads writes back to the same checkpoint. (The optimiser state is kept as
//! bytes here; `--resume` hands them to burn's own record reader, which is not fuzzed: the
//! target is built without burn.)
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures_train::train::checkpoint::Checkpoint;
use stylegestures_weights::PadMode;

fuzz_target!(|data: &[u8]| {
    let Ok(ck) = Checkpoint::from_bytes(data) else {
        return;
    };
    let again = Checkpoint::from_bytes(&ck.to_bytes().expect("a loaded checkpoint serialises"))
        .expect("a written checkpoint loads");
    assert!(again.params == ck.params && again.step == ck.step && again.rng == ck.rng);
    assert!(again.optimizer == ck.optimizer);
    let p = &ck.params;
    let meta = BlobMeta::stylegestures_default(16000, PadMode::Constant, p.pose_dim, p.control_dim);
    let _ = build_blob(p, &meta, Quant::Int8);
});
