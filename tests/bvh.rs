//! BVH parser/writer, rotation maths and pose-layout tests on the real fixtures in
//! tests/fixtures/bvh (see README.md and MANIFEST.tsv there).

use glam::{DMat3, DVec3};
use std::collections::{BTreeSet, HashMap};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::sync::OnceLock;
use stylegestures::motion::bvh::{Bvh, BvhError};
use stylegestures::motion::pose::{
    bvh_to_features, constant_frame, decimate, features_to_bvh, hip_centric, mirror, PoseLayout,
    GENEA_JOINTS,
};
use stylegestures::motion::rotation::{
    euler_to_quat, expmap_to_quat, quat_to_euler, quat_to_expmap, rotation_distance_deg,
    unroll_expmaps, Axis,
};

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bvh")
}

struct Row {
    joints: usize,
    channels: usize,
    frames_header: usize,
    frame_lines: usize,
    fps: f64,
}

fn manifest() -> HashMap<String, Row> {
    let text = std::fs::read_to_string(fixture_dir().join("MANIFEST.tsv")).expect("MANIFEST.tsv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (cf, cj, cc, cfh, cfl, cfps) = (
        col("file"),
        col("joints"),
        col("channels"),
        col("frames_header"),
        col("frame_lines"),
        col("fps"),
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<&str> = l.split('\t').collect();
            (
                v[cf].to_string(),
                Row {
                    joints: v[cj].parse().expect("joints"),
                    channels: v[cc].parse().expect("channels"),
                    frames_header: v[cfh].parse().expect("frames_header"),
                    frame_lines: v[cfl].parse().expect("frame_lines"),
                    fps: v[cfps].parse().expect("fps"),
                },
            )
        })
        .collect()
}

/// Every .bvh fixture, parsed once: (file name, text, parsed).
fn fixtures() -> &'static Vec<(String, String, Bvh)> {
    static F: OnceLock<Vec<(String, String, Bvh)>> = OnceLock::new();
    F.get_or_init(|| {
        let mut names: Vec<String> = std::fs::read_dir(fixture_dir())
            .expect("fixture dir")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".bvh"))
            .collect();
        names.sort();
        assert!(names.len() >= 8, "fixtures missing: {names:?}");
        names
            .into_iter()
            .map(|n| {
                let text = std::fs::read_to_string(fixture_dir().join(&n)).expect("read");
                let b = Bvh::parse(&text).unwrap_or_else(|e| panic!("{n}: {e}"));
                (n, text, b)
            })
            .collect()
    })
}

/// Frame indices to check in slow per-frame tests: at most ~400 per file, always first and last.
fn sample_frames(n: usize) -> Vec<usize> {
    let step = (n / 400).max(1);
    let mut v: Vec<usize> = (0..n).step_by(step).collect();
    if n > 0 && v.last() != Some(&(n - 1)) {
        v.push(n - 1);
    }
    v
}

#[test]
fn every_fixture_parses_with_manifest_counts() {
    let m = manifest();
    for (name, text, b) in fixtures() {
        let row = m
            .get(name)
            .unwrap_or_else(|| panic!("{name} not in MANIFEST.tsv"));
        assert_eq!(b.joints.len(), row.joints, "{name} joints");
        assert_eq!(b.num_channels, row.channels, "{name} channels");
        // The header's frame count is authoritative; extra data lines are ignored.
        assert_eq!(b.frames(), row.frames_header, "{name} frames");
        assert!((b.fps() - row.fps).abs() < 0.01, "{name} fps {}", b.fps());
        let (_, report) = Bvh::parse_with_report(text).expect("parse");
        assert_eq!(report.header_frames, row.frames_header);
        assert_eq!(
            report.ignored_data_lines,
            row.frame_lines - row.frames_header,
            "{name}"
        );
        b.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn boxing_toes_extra_line_kept_by_header_and_too_few_is_error() {
    let (_, text, b) = fixtures()
        .iter()
        .find(|(n, _, _)| n == "assimp-testmodels__Boxing_Toes.bvh")
        .expect("Boxing_Toes fixture");
    assert_eq!(b.frames(), 3069);
    let (_, r) = Bvh::parse_with_report(text).expect("parse");
    assert_eq!(r.ignored_data_lines, 1);
    // Kept frames are the first 3069 data lines.
    let last_kept_line = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .rev()
        .nth(1)
        .expect("line");
    let vals: Vec<f64> = last_kept_line
        .split_whitespace()
        .map(|t| t.parse().expect("num"))
        .collect();
    assert_eq!(vals.as_slice(), b.frame(3068));
    // Drop the last two data lines: now fewer than the header says.
    let mut lines: Vec<&str> = text.lines().collect();
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    lines.truncate(lines.len() - 2);
    let short = lines.join("\n");
    match Bvh::parse(&short) {
        Err(BvhError::TooFewFrames {
            expected: 3069,
            found: 3068,
        }) => {}
        other => panic!("expected TooFewFrames, got {other:?}"),
    }
}

#[test]
fn write_then_parse_keeps_every_channel() {
    for (name, _, b) in fixtures() {
        let again =
            Bvh::parse(&b.to_bvh_string()).unwrap_or_else(|e| panic!("{name} rewrite: {e}"));
        assert_eq!(again.joints.len(), b.joints.len());
        assert_eq!(again.num_channels, b.num_channels);
        assert_eq!(again.frames(), b.frames());
        assert!((again.frame_time - b.frame_time).abs() < 1e-12);
        for (ja, jb) in again.joints.iter().zip(&b.joints) {
            assert_eq!(ja.name, jb.name);
            assert_eq!(ja.parent, jb.parent);
            assert_eq!(ja.channels, jb.channels);
            assert_eq!(ja.end_site.is_some(), jb.end_site.is_some());
            for k in 0..3 {
                assert!((ja.offset[k] - jb.offset[k]).abs() < 1e-9);
            }
        }
        let worst = again
            .motion
            .iter()
            .zip(&b.motion)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-4, "{name}: max channel difference {worst}");
        let h = Bvh::parse_hierarchy(&b.hierarchy_text())
            .unwrap_or_else(|e| panic!("{name} hierarchy: {e}"));
        assert_eq!(h.joints, b.joints, "{name}");
        assert_eq!(h.frames(), 0);
    }
}

#[test]
fn euler_expmap_euler_is_identity_as_rotations() {
    let mut orders = BTreeSet::new();
    for (name, _, b) in fixtures() {
        for (j, joint) in b.joints.iter().enumerate() {
            let Some(order) = joint.rotation_order() else {
                continue;
            };
            orders.insert(order.map(|a| a.name()).concat());
            for f in sample_frames(b.frames()) {
                let e = b.joint_euler(f, j).expect("euler");
                let q = euler_to_quat(e, order);
                let v = quat_to_expmap(q);
                assert!(DVec3::from_array(v).length() <= PI + 1e-9);
                let e2 = quat_to_euler(expmap_to_quat(v), order);
                let d = rotation_distance_deg(q, euler_to_quat(e2, order));
                assert!(
                    d <= 1e-4,
                    "{name} joint {} frame {f}: {e:?} -> {e2:?} differs by {d} deg",
                    joint.name
                );
                // Also as matrices.
                let m1 = DMat3::from_quat(q);
                let m2 = DMat3::from_quat(euler_to_quat(e2, order));
                let diff = (m1 - m2)
                    .to_cols_array()
                    .iter()
                    .map(|x| x.abs())
                    .fold(0.0, f64::max);
                assert!(diff < 1e-6, "{name}: matrix diff {diff}");
            }
        }
    }
    // ZYX, ZXY, XYZ, YXZ occur in the fixtures; all 6 are covered by the explicit-product test.
    assert!(orders.len() >= 4, "{orders:?}");
}

/// The largest step between consecutive rotation vectors.
fn largest_jump(seq: &[[f64; 3]]) -> f64 {
    seq.windows(2)
        .map(|w| (DVec3::from_array(w[1]) - DVec3::from_array(w[0])).length())
        .fold(0.0, f64::max)
}

#[test]
fn unrolling_removes_a_known_jump() {
    // A turn about Z from 170 to 190 degrees: the canonical rotation vectors (angle <= 180)
    // flip from +Z*~pi to -Z*~pi at 180, a jump of ~2 pi. Unrolled, each step is 1 degree.
    let mut seq: Vec<[f64; 3]> = (170..=190)
        .map(|deg| {
            quat_to_expmap(euler_to_quat(
                [deg as f64, 0.0, 0.0],
                [Axis::Z, Axis::X, Axis::Y],
            ))
        })
        .collect();
    let raw = seq.clone();
    assert!(
        largest_jump(&raw) > 6.0,
        "the input has its jump: {}",
        largest_jump(&raw)
    );
    unroll_expmaps(&mut seq);
    let step = 1f64.to_radians();
    assert!(
        (largest_jump(&seq) - step).abs() < 1e-9,
        "unrolled steps are 1 degree: {}",
        largest_jump(&seq)
    );
    for (a, r) in seq.iter().zip(&raw) {
        assert!(rotation_distance_deg(expmap_to_quat(*a), expmap_to_quat(*r)) < 1e-6);
    }
}

#[test]
fn unrolled_expmaps_never_jump_by_more_than_pi() {
    for (name, _, b) in fixtures() {
        for (j, joint) in b.joints.iter().enumerate() {
            let Some(order) = joint.rotation_order() else {
                continue;
            };
            let mut seq: Vec<[f64; 3]> = (0..b.frames())
                .map(|f| quat_to_expmap(euler_to_quat(b.joint_euler(f, j).expect("euler"), order)))
                .collect();
            let raw = seq.clone();
            unroll_expmaps(&mut seq);
            for (t, w) in seq.windows(2).enumerate() {
                let d = (DVec3::from_array(w[1]) - DVec3::from_array(w[0])).length();
                assert!(
                    d <= PI,
                    "{name} joint {} frame {}: jump {d}",
                    joint.name,
                    t + 1
                );
            }
            // Same rotations.
            for (a, r) in seq.iter().zip(&raw).step_by(17) {
                assert!(rotation_distance_deg(expmap_to_quat(*a), expmap_to_quat(*r)) < 1e-6);
            }
        }
    }
}

#[test]
fn features_round_trip_on_fixtures() {
    let mut rich = 0;
    for (name, _, b) in fixtures() {
        let layout = PoseLayout::reference_order_present(b, &GENEA_JOINTS).expect("layout");
        if layout.is_empty() {
            continue;
        }
        if layout.len() >= 5 {
            rich += 1;
        }
        // Reverse hierarchy order.
        assert!(layout.joints.windows(2).all(|w| w[0] > w[1]), "{name}");
        assert_eq!(layout.feature_names().len(), layout.dim());
        let feats = bvh_to_features(b, &layout).expect("features");
        assert_eq!(feats.len(), b.frames() * layout.dim());
        let cf = constant_frame(b);
        let template = Bvh::parse_hierarchy(&b.hierarchy_text()).expect("template");
        let back = features_to_bvh(&template, &layout, &cf, &feats, b.frame_time).expect("back");
        assert_eq!(back.frames(), b.frames());
        let selected: BTreeSet<usize> = layout
            .joints
            .iter()
            .flat_map(|&j| b.joints[j].rotation_columns().expect("rot cols"))
            .collect();
        for f in sample_frames(b.frames()) {
            for &j in &layout.joints {
                let q1 = b.joint_rotation(f, j).expect("q1");
                let q2 = back.joint_rotation(f, j).expect("q2");
                let d = rotation_distance_deg(q1, q2);
                assert!(d <= 1e-4, "{name} {} frame {f}: {d} deg", b.joints[j].name);
            }
            for (c, (&v, &k)) in back.frame(f).iter().zip(&cf).enumerate() {
                if !selected.contains(&c) {
                    assert_eq!(v, k, "{name}: channel {c} not from the constant frame");
                }
            }
        }
        // Features of the written motion equal the original features (same unrolled vectors).
        let again = bvh_to_features(&back, &layout).expect("features again");
        let worst = again
            .iter()
            .zip(&feats)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-6,
            "{name}: feature round trip differs by {worst}"
        );
    }
    assert!(rich >= 3, "only {rich} fixtures have >= 5 GENEA joints");
}

#[test]
fn missing_joints_are_named() {
    let (_, _, b) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("01_01"))
        .expect("01_01");
    let e = PoseLayout::reference_order(b, &GENEA_JOINTS)
        .unwrap_err()
        .to_string();
    assert!(e.contains("Spine2") && e.contains("Spine3"), "{e}");
}

#[test]
fn mirroring_twice_is_identity() {
    for (name, _, b) in fixtures() {
        let m = mirror(b).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mm = mirror(&m).expect("mirror twice");
        let worst = mm
            .motion
            .iter()
            .zip(&b.motion)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "{name}: {worst}");
    }
    // The swap really happens: mirrored LeftArm = RightArm with X kept, Y and Z negated.
    let (_, _, b) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("01_01"))
        .expect("01_01");
    let m = mirror(b).expect("mirror");
    let (l, r) = (
        b.joint_index("LeftArm").expect("l"),
        b.joint_index("RightArm").expect("r"),
    );
    let order = b.rotation_order(l).expect("order");
    for f in [0, 100, 1000] {
        let er = b.joint_euler(f, r).expect("er");
        let ml = m.joint_euler(f, l).expect("ml");
        for k in 0..3 {
            let expect = if order[k] == Axis::X { er[k] } else { -er[k] };
            assert_eq!(ml[k], expect);
        }
        let xr = b.joints[0]
            .channel_index(stylegestures::motion::bvh::Channel::Xposition)
            .expect("x");
        assert_eq!(m.frame(f)[xr], -b.frame(f)[xr]);
    }
}

#[test]
fn hip_centric_zeroes_root() {
    let (_, _, b) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("01_01"))
        .expect("01_01");
    let mut c = b.clone();
    hip_centric(&mut c);
    let root = &c.joints[0];
    for f in sample_frames(c.frames()) {
        let row = c.frame(f);
        for k in 0..root.channels.len() {
            assert_eq!(row[root.channel_start + k], 0.0);
        }
        assert_eq!(
            row[root.channels.len()..],
            b.frame(f)[root.channels.len()..]
        );
    }
}

#[test]
fn decimation_120_to_20_keeps_every_6th_and_24_is_rejected() {
    let (_, _, b) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("01_01"))
        .expect("01_01");
    assert!((b.fps() - 120.0).abs() < 0.01);
    let d = decimate(b, 20.0).expect("decimate");
    assert_eq!(d.frames(), b.frames().div_ceil(6));
    assert!((d.fps() - 20.0).abs() < 1e-9);
    for i in 0..d.frames() {
        assert_eq!(d.frame(i), b.frame(6 * i));
    }
    let (_, _, b24) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("test3"))
        .expect("test3");
    assert!((b24.fps() - 24.0).abs() < 0.01);
    let e = decimate(b24, 20.0).unwrap_err().to_string();
    assert!(e.contains("not an integer"), "{e}");
    assert!(decimate(b, 25.0).is_err());
}

fn explicit(axis: Axis, deg: f64) -> DMat3 {
    let (s, c) = deg.to_radians().sin_cos();
    let rows = match axis {
        Axis::X => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        Axis::Y => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        Axis::Z => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    };
    DMat3::from_cols_array_2d(&rows).transpose()
}

#[test]
fn six_euler_orders_match_explicit_matrix_products() {
    use Axis::*;
    let orders = [
        [X, Y, Z],
        [X, Z, Y],
        [Y, X, Z],
        [Y, Z, X],
        [Z, X, Y],
        [Z, Y, X],
    ];
    for order in orders {
        for a in [[25.0, -40.0, 70.0], [-150.0, 10.0, 95.0], [5.0, 89.9, -5.0]] {
            let m = explicit(order[0], a[0]) * explicit(order[1], a[1]) * explicit(order[2], a[2]);
            let q = euler_to_quat(a, order);
            let diff = (DMat3::from_quat(q) - m)
                .to_cols_array()
                .iter()
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            assert!(diff < 1e-12, "{order:?}");
            let back = quat_to_euler(q, order);
            for k in 0..3 {
                assert!((back[k] - a[k]).abs() < 1e-6, "{order:?} {a:?} -> {back:?}");
            }
        }
    }
}

#[test]
fn genea_asset_has_all_15_joints() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/genea_upper_body.bvh");
    let b = Bvh::from_file(&p).expect("asset parses");
    for j in GENEA_JOINTS {
        assert!(b.joints.iter().any(|x| x.name == j), "{j} missing");
    }
    let layout = PoseLayout::reference_order(&b, &GENEA_JOINTS).expect("layout");
    assert_eq!(layout.dim(), 45);
    assert_eq!(b.joints[0].channels.len(), 6);
    assert!(b.joints[1..]
        .iter()
        .all(|j| j.channels.len() == 3 && j.rotation_order() == Some([Axis::Z, Axis::X, Axis::Y])));
    assert!((b.fps() - 60.0).abs() < 0.01);
    assert!(b.frames() >= 2);
}

#[test]
fn from_file_error_names_the_file() {
    let e = Bvh::from_file("/nonexistent/dir/nothing.bvh")
        .unwrap_err()
        .to_string();
    assert!(e.contains("nothing.bvh"), "{e}");
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("broken.bvh");
    std::fs::write(&p, "HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n}\n").expect("write");
    let e = Bvh::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("broken.bvh") && e.contains("line 4"), "{e}");
}

#[test]
fn truncated_and_garbled_inputs_never_panic() {
    let small: Vec<&(String, String, Bvh)> = fixtures()
        .iter()
        .filter(|(_, t, _)| t.len() < 200_000)
        .collect();
    assert!(!small.is_empty());
    // Every prefix of the small example files (step through the longer ones).
    for (_, text, _) in &small {
        let step = (text.len() / 400).max(1);
        let mut i = 0;
        while i <= text.len() {
            if text.is_char_boundary(i) {
                let _ = Bvh::parse(&text[..i]);
                let _ = Bvh::parse_hierarchy(&text[..i]);
            }
            i += step;
        }
    }
    // Deterministic garbling: overwrite, delete or duplicate bytes of the spec example.
    let (_, text, _) = fixtures()
        .iter()
        .find(|(n, _, _)| n.contains("bvhio"))
        .expect("bvhio");
    let bytes = text.as_bytes();
    let alphabet = b"{} \n\r\t-.0123456789eEXYZrotationpsiJOINTRCHANELSMfF:";
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..2000 {
        let mut v = bytes.to_vec();
        let edits = 1 + (rnd() % 4) as usize;
        for _ in 0..edits {
            if v.is_empty() {
                break;
            }
            let pos = (rnd() as usize) % v.len();
            match rnd() % 3 {
                0 => v[pos] = alphabet[(rnd() as usize) % alphabet.len()],
                1 => {
                    v.remove(pos);
                }
                _ => {
                    let end = (pos + (rnd() as usize) % 40).min(v.len());
                    let chunk = v[pos..end].to_vec();
                    v.splice(pos..pos, chunk);
                }
            }
        }
        let s = String::from_utf8_lossy(&v);
        if let Ok(b) = Bvh::parse(&s) {
            // Whatever parses must write and parse back, and survive the pose functions.
            let again = Bvh::parse(&b.to_bvh_string()).expect("rewrite of parsed garble");
            assert_eq!(again.frames(), b.frames());
            let _ = mirror(&b);
            if let Ok(l) = PoseLayout::reference_order_present(&b, &GENEA_JOINTS) {
                let _ = bvh_to_features(&b, &l);
            }
        }
    }
}
