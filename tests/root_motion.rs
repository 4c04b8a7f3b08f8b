//! A full-body blob's root motion on the host: `MotionWriter` integrates it, and refuses a
//! blob whose root motion names a pose joint that is not the skeleton's root (the no_std
//! validation cannot see the hierarchy, so the host checks it).

use stylegestures::flow::to_bvh::MotionWriter;
use stylegestures_runtime::Model;
use stylegestures_weights::Blob;

fn seed() -> Vec<u8> {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fuzz/seeds/weights_loader/tiny_full_body_int8.sgw"
    );
    std::fs::read(p).expect("the full-body fuzz seed (tests/fuzz_seeds.rs makes it)")
}

#[test]
fn the_root_travels_by_its_velocity_features() {
    let bytes = seed();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut writer = MotionWriter::new(&model).unwrap();
    // Features: the root's map (still), its offset (0, 90, 0), then a step of 2 forward
    // (dz) and no turn, for 3 frames: the root moves 2 per frame along +Z after frame 0.
    let frame = [0.0, 0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 2.0, 0.0];
    let features: Vec<f64> = frame.iter().copied().cycle().take(27).collect();
    let motion = writer.motion(&features).unwrap();
    let z: Vec<f64> = (0..3).map(|f| motion.frame(f)[2]).collect();
    assert_eq!(z, vec![0.0, 2.0, 4.0]);
    assert!((0..3).all(|f| motion.frame(f)[1] == 90.0));
    // Non-finite features are an error, not NaN in the motion.
    let mut bad = features.clone();
    bad[8] = f64::NAN;
    assert!(writer.motion(&bad).is_err());
}

#[test]
fn root_motion_on_a_joint_that_is_not_the_root_is_refused() {
    // A constant value for each of the 9 channels of the skeleton below.
    let frame = stylegestures_weights::OwnedTensor::vector(&[0.0; 9]).unwrap();
    let bytes = seed();
    let mut blob = Blob::from_bytes(&bytes).unwrap();
    let hierarchy = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition \
                     Zposition Zrotation Xrotation Yrotation\n\tJOINT Chest\n\t{\n\t\tOFFSET 0 \
                     10 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\
                     \t\t\tOFFSET 0 10 0\n\t\t}\n\t}\n}\n";
    if let Some(sk) = blob.skeleton.as_mut() {
        sk.hierarchy = hierarchy;
        sk.constant_frame = frame.view();
        sk.pose_joints = "Chest";
    }
    let changed = blob.to_vec().unwrap();
    let model = Model::from_bytes(&changed).unwrap();
    let err = MotionWriter::new(&model)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("not the skeleton's root"), "{err}");
}
