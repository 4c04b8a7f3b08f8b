//! Full body end to end: `make-demo-data --body full` data (weight shifts, steps, planted
//! feet), a small model trained on them with `body = "full"`, exported, and `synth`'s root
//! path and feet checked against the data's own.
//!
//! What must hold (issue "the paper's controls", full body): the synthesised root path is
//! continuous (no per-frame step beyond the data's largest) and the feet stay near the floor
//! (within the data's foot-height range). The bounds come from the data, at the model's
//! 20 fps; the tolerance on the feet is the data's own spread of foot heights again (see
//! `FOOT_SLACK_OF_RANGE`).

use std::path::Path;
use stylegestures::flow::export::Quant;
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::genea::floor_measures;
use stylegestures::motion::root::Body;
use stylegestures::motion::stats::joint_positions;
use stylegestures_train::demo::{make_demo_data, DemoOptions};
use stylegestures_train::train::TrainConfig;
use stylegestures_train::training::{export_run, run_training, TrainOptions};

/// A sample's foot may leave the data's foot-height range by this fraction of the range
/// (a model's feet are a few tenths of a cm noisier than IK-planted ones; the range is the
/// physical scale: heel on the floor to a foot lifted in a step).
const FOOT_SLACK_OF_RANGE: f64 = 0.25;

/// Per-frame horizontal root steps and ankle heights of `bvh` at 20 fps.
struct Trace {
    max_root_step: f64,
    foot_min: f64,
    foot_max: f64,
    root_travel: f64,
    frames: usize,
}

fn trace(bvh: &Bvh) -> Trace {
    let motion = stylegestures::motion::pose::decimate(bvh, 20.0).unwrap_or_else(|_| bvh.clone());
    let pos = joint_positions(&motion);
    let feet = ["RightFoot", "LeftFoot"].map(|j| motion.joint_index(j).expect(j));
    let fps = motion.fps();
    let m = floor_measures(&pos, 0, &feet, fps).expect("a root, feet and frames");
    let minutes = pos.len().saturating_sub(1) as f64 / fps / 60.0;
    Trace {
        max_root_step: m.largest_root_step,
        foot_min: m.foot_height[0],
        foot_max: m.foot_height[1],
        root_travel: m.travel_per_minute * minutes,
        frames: pos.len(),
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join("bvh"))
        .unwrap()
        .map(|e| {
            e.unwrap()
                .path()
                .file_stem()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_full_body_model_steps_continuously_with_its_feet_on_the_floor() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let opts = DemoOptions {
        files: 8,
        seconds_per_file: 30.0,
        seed: 601,
        full_body: true,
        ..DemoOptions::default()
    };
    make_demo_data(&data, &opts).unwrap();

    // The data's own bounds, over every file.
    let mut data_step: f64 = 0.0;
    let (mut data_travel, mut data_frames) = (0.0, 0usize);
    let (mut foot_min, mut foot_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for name in names(&data) {
        let t = trace(&Bvh::from_file(data.join("bvh").join(format!("{name}.bvh"))).unwrap());
        data_step = data_step.max(t.max_root_step);
        data_travel += t.root_travel;
        data_frames += t.frames;
        foot_min = foot_min.min(t.foot_min);
        foot_max = foot_max.max(t.foot_max);
    }
    let slack = FOOT_SLACK_OF_RANGE * (foot_max - foot_min);
    eprintln!(
        "data: largest root step {data_step:.3} per frame, feet {foot_min:.2}..{foot_max:.2}"
    );

    let cfg = TrainConfig {
        body: Body::Full,
        k: 2,
        hidden: 32,
        lookahead: 5,
        batch_size: 20,
        steps: 300,
        warmup: 100,
        // The bundled recipe's (models/default.toml): every past pose seen, noise on them in
        // training, the exp coupling scale; without these, a model this small and brief
        // makes samples whose root jumps by more than the data's largest step now and then.
        pose_dropout: 0.0,
        pose_noise: 0.25,
        pose_offset_noise: 0.5,
        coupling_bound: 3.0,
        lr: 3e-3,
        control_gain: 0.3,
        log_every: 50,
        val_every: 0,
        checkpoint_every: 0,
        sample_every: 0,
        progress: false,
        seed: 3,
        ..TrainConfig::default()
    };
    let run = tmp.path().join("run");
    run_training(&data, &run, &cfg, &TrainOptions::default()).unwrap();
    let blob = export_run(&run, Quant::F32, 1.0).unwrap();
    let model = stylegestures::flow::synthesis::model(&blob).unwrap();
    assert!(
        model.blob().root.is_some(),
        "the blob records the root motion"
    );

    let held = std::fs::read_to_string(data.join("heldout.txt")).unwrap();
    let name = held.split_whitespace().next().unwrap();
    let wav = data.join("audio").join(format!("{name}.wav"));
    for (seed, temperature) in [(0, 1.0), (1, 1.0), (0, 0.0)] {
        let poses =
            stylegestures::flow::synthesis::synth_wav(&model, &wav, seed, temperature).unwrap();
        let text = stylegestures::flow::to_bvh::poses_to_bvh(&model, &poses).unwrap();
        let out = Bvh::parse(&text).unwrap();
        // Frame by frame (as `stream` writes) gives the same motion as all frames at once:
        // the root's integration carries over from call to call.
        let whole = stylegestures::flow::to_bvh::poses_to_motion(&model, &poses).unwrap();
        let mut writer = stylegestures::flow::to_bvh::MotionWriter::new(&model).unwrap();
        let d = model.sizes().pose;
        let mut streamed = Vec::new();
        for frame in poses.features.chunks_exact(d) {
            let f64s: Vec<f64> = frame.iter().map(|&v| v as f64).collect();
            streamed.extend(writer.motion(&f64s).unwrap().motion);
        }
        assert_eq!(
            streamed, whole.motion,
            "streamed frames differ from one pass"
        );
        let t = trace(&out);
        eprintln!(
            "seed {seed}, temperature {temperature}: largest root step {:.3}, travel {:.1}, feet {:.2}..{:.2}",
            t.max_root_step, t.root_travel, t.foot_min, t.foot_max
        );
        assert!(
            t.max_root_step <= data_step,
            "the root jumps {:.3} in one frame; the data's largest step is {data_step:.3}",
            t.max_root_step
        );
        // The root does travel: the integration uses the sampled steps and turns. Sampled
        // (temperature 1), at least a quarter of the data's distance per frame; the mode
        // (temperature 0) is the still centre of the distribution, so only some.
        let data_rate = data_travel / data_frames.max(1) as f64;
        let rate = t.root_travel / t.frames.max(1) as f64;
        let floor = if temperature > 0.0 {
            0.25 * data_rate
        } else {
            0.01 * data_rate
        };
        assert!(
            rate >= floor,
            "the root travels {rate:.3} per frame, the data {data_rate:.3}"
        );
        assert!(
            t.foot_min >= foot_min - slack && t.foot_max <= foot_max + slack,
            "feet at {:.2}..{:.2}, the data's {foot_min:.2}..{foot_max:.2} (slack {slack:.2})",
            t.foot_min,
            t.foot_max
        );
    }
}

/// The data's own poses, decoded by an exported blob's motion writer, give back the source
/// motion: the root's height and per-frame floor steps and every joint's distance from the
/// root, frame by frame, as in the source BVH at 20 fps. A blob whose root offset and
/// velocity features were swapped (validation accepts either order), or a wrong sign or axis
/// in the coding, would not. The tolerance, 0.01 cm, is far below any motion and far above
/// the f32 rounding of the stored features (about 1e-5 cm on 100 cm).
#[test]
fn the_data_s_own_poses_decode_to_the_source_motion() {
    use stylegestures_train::dataset::Dataset;
    use stylegestures_train::training::RunData;
    const TOLERANCE_CM: f64 = 0.01;
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let opts = DemoOptions {
        files: 2,
        seconds_per_file: 20.0,
        seed: 602,
        full_body: true,
        ..DemoOptions::default()
    };
    make_demo_data(&data, &opts).unwrap();
    // One step is enough: only the blob's layout (scalers, skeleton, root coding) is used.
    let cfg = TrainConfig {
        body: Body::Full,
        k: 1,
        hidden: 4,
        lookahead: 2,
        batch_size: 2,
        steps: 1,
        warmup: 1,
        log_every: 0,
        val_every: 0,
        checkpoint_every: 0,
        sample_every: 0,
        progress: false,
        ..TrainConfig::default()
    };
    let run = tmp.path().join("run");
    run_training(&data, &run, &cfg, &TrainOptions::default()).unwrap();
    let blob = export_run(&run, Quant::F32, 1.0).unwrap();
    let model = stylegestures::flow::synthesis::model(&blob).unwrap();
    let ds = Dataset::load(&data, &RunData::load(&run).unwrap().dataset).unwrap();
    let seq = &ds.valid[0];
    let mut pose = seq.pose.clone();
    ds.destandardise_pose(&mut pose);
    let features: Vec<f64> = pose.iter().map(|&v| v as f64).collect();
    let decode = |model: &stylegestures_runtime::Model<'_>| {
        let mut writer = stylegestures::flow::to_bvh::MotionWriter::new(model).unwrap();
        joint_positions(&writer.motion(&features).unwrap())
    };
    let decoded = decode(&model);
    let source_bvh = Bvh::from_file(data.join("bvh").join(format!("{}.bvh", seq.name))).unwrap();
    let source =
        joint_positions(&stylegestures::motion::pose::decimate(&source_bvh, 20.0).unwrap());
    assert_eq!(
        decoded.len(),
        source.len(),
        "one decoded frame per source frame"
    );
    let root = 0;
    // The joints the pose fixes: every ancestor's rotation is a pose joint's (the reference's
    // full-body list leaves out some of the demo skeleton's spine and neck joints, which the
    // writer holds at their neutral values, so joints below them differ by design).
    let posed: Vec<&str> = model
        .blob()
        .skeleton
        .unwrap()
        .pose_joints
        .split('\n')
        .collect();
    let exact: Vec<usize> = (0..source_bvh.joints.len())
        .filter(|&j| {
            let mut a = source_bvh.joints[j].parent;
            while let Some(p) = a {
                if !posed.contains(&source_bvh.joints[p].name.as_str()) {
                    return false;
                }
                a = source_bvh.joints[p].parent;
            }
            true
        })
        .collect();
    assert!(exact.len() >= 10, "{exact:?}");
    let difference = |decoded: &[Vec<glam::DVec3>]| {
        let mut worst: f64 = 0.0;
        for f in 0..source.len() {
            let (s, d) = (&source[f], &decoded[f]);
            worst = worst.max((s[root].y - d[root].y).abs());
            if f > 0 {
                let step = |p: &[Vec<glam::DVec3>]| {
                    let v = p[f][root] - p[f - 1][root];
                    v.x.hypot(v.z)
                };
                worst = worst.max((step(&source) - step(decoded)).abs());
            }
            for &j in &exact {
                let e = (s[j].distance(s[root]) - d[j].distance(d[root])).abs();
                worst = worst.max(e);
            }
        }
        worst
    };
    let worst = difference(&decoded);
    // The root does travel in this file (so the steps are not trivially zero).
    let path = trace(&source_bvh).root_travel;
    eprintln!(
        "{}: largest difference {worst:.2e} cm over {} frames; the root travels {path:.1} cm",
        seq.name,
        source.len()
    );
    assert!(path > 1.0, "the source's root travels only {path:.3} cm");
    assert!(
        worst <= TOLERANCE_CM,
        "decoded motion differs from the source by {worst:.4} cm"
    );
    // The check can fail: the same blob with the root's offset and velocity features swapped
    // (which validation accepts) decodes to another motion.
    let mut swapped = stylegestures_weights::Blob::from_bytes(&blob).unwrap();
    let root_coding = swapped.root.as_mut().unwrap();
    std::mem::swap(&mut root_coding.offset, &mut root_coding.velocity);
    let swapped = swapped.to_vec().unwrap();
    let wrong = difference(&decode(
        &stylegestures::flow::synthesis::model(&swapped).unwrap(),
    ));
    assert!(
        wrong > 1.0,
        "a swapped root coding decodes within {wrong:.4} cm"
    );
}
