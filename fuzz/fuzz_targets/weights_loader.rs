//! No byte string may make the loader (or a synthesizer built on what it accepts) panic.
//! Each input is tried as-is and again with a correct CRC appended, so that the fuzzer
//! reaches postcard decoding and shape validation instead of stopping at the checksum.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures_runtime::{Model, Synthesizer};
use stylegestures_weights::crc32;

fn exercise(bytes: &[u8]) {
    let Ok(model) = Model::from_bytes(bytes) else {
        return;
    };
    // Accepted: a few frames must run without panicking (cap the arena so a huge model
    // cannot exhaust memory).
    let len = model.arena_len();
    if len > 1 << 22 {
        return;
    }
    let mut arena = vec![0f32; len];
    let Ok(mut synth) = Synthesizer::new(&model, &mut arena, 1) else {
        return;
    };
    let c = model.sizes().control;
    let frame = vec![0.5f32; c];
    let mut sink = |_p: stylegestures_runtime::PoseFrame<'_>| {};
    for _ in 0..(model.sizes().window + 1).min(64) {
        let _ = synth.push_control(&frame, &mut sink);
    }
    // A stream takes control frames or PCM: start a PCM one.
    synth.reset();
    let _ = synth.push_pcm(&[0.1; 300], &mut sink);
    let _ = synth.finish(&mut sink);
}

fuzz_target!(|data: &[u8]| {
    exercise(data);
    let mut fixed = data.to_vec();
    fixed.extend_from_slice(&crc32(data).to_le_bytes());
    exercise(&fixed);
});
