//! Synthesis allocates nothing per frame: a counting global allocator sees zero
//! allocations on the synthesising thread while control frames and PCM are pushed and the
//! synthesizer finishes. (Only that thread counts: the test harness's own threads allocate
//! when they please.)

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{measure, Counting};
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn no_allocation_per_frame() {
    let blob = stylegestures::flow::synthesis::DEFAULT_MODEL;
    let model = Model::from_bytes(blob).unwrap();
    let mut arena = vec![0f32; model.arena_len()];
    let control = vec![0.25f32; model.sizes().control];
    let pcm: Vec<f32> = (0..16000).map(|i| (i as f32 * 0.05).sin() * 0.3).collect();
    let mut synth = Synthesizer::new(&model, &mut arena, 3).unwrap();
    let mut poses = 0usize;
    let mut checksum = 0f32;
    let mut sink = |p: PoseFrame<'_>| {
        poses += 1;
        checksum += p.features[0];
    };
    let run = measure(|| {
        for _ in 0..60 {
            synth.push_control(&control, &mut sink).unwrap();
        }
        synth.reset();
        for chunk in pcm.chunks(333) {
            synth.push_pcm(chunk, &mut sink).unwrap();
        }
        synth.finish(&mut sink).unwrap();
    });
    assert_eq!(run.allocations, 0, "synthesis allocated");
    // Control frames are used as given (no padding): the last `lookahead` of them only look
    // ahead. One second of audio gives 21 centred frames, all posed after `finish`.
    let lookahead = model.sizes().lookahead;
    assert_eq!(
        poses,
        60 - lookahead + 21,
        "{} from control, 21 from one second of audio",
        60 - lookahead
    );
    assert!(checksum.is_finite());
}
