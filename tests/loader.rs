//! The blob loader rejects every kind of damage with an error, never a panic.

mod common;
use common::*;
use stylegestures::flow::export::Quant;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_runtime::Model;
use stylegestures_weights::{crc32, rows4_index, Blob, Error, Tensor, TensorData};

/// An int8 blob with row-major matrices, which every format version can hold.
fn blob() -> Vec<u8> {
    with_row_major_int8(&import_fixture("small_gru", Quant::Int8))
}

/// Calls `f` on every matrix of `b` (the tensors a kernel multiplies).
fn each_matrix<'a>(b: &mut Blob<'a>, f: &mut dyn FnMut(&mut Tensor<'a>)) {
    for s in b.steps.iter_mut() {
        f(&mut s.inverse);
        f(&mut s.out_w);
        for l in s.layers.iter_mut() {
            f(&mut l.w_ih);
            f(&mut l.w_hh);
        }
        if let Some(fw) = &mut s.forward {
            f(&mut fw.weight);
        }
    }
}

/// `bytes` (a valid blob) with its interleaved int8 matrices stored row-major, as exporters
/// before format 7 wrote them: the same values, so the same blob for an older version.
fn with_row_major_int8(bytes: &[u8]) -> Vec<u8> {
    let blob = Blob::from_bytes(bytes).unwrap();
    let mut plain: Vec<Vec<u8>> = Vec::new();
    each_matrix(&mut blob.clone(), &mut |t| {
        if let TensorData::I8Rows4 { values, .. } = t.data {
            let (rows, cols) = (t.rows as usize, t.cols as usize);
            plain.push(
                (0..rows * cols)
                    .map(|i| values[rows4_index(cols, i / cols, i % cols).unwrap()])
                    .collect(),
            );
        }
    });
    let mut b: Blob<'_> = blob.clone();
    let mut next = plain.iter();
    each_matrix(&mut b, &mut |t| {
        if let TensorData::I8Rows4 { scales, .. } = t.data {
            let values = next.next().unwrap();
            t.data = TensorData::I8 { scales, values };
        }
    });
    b.to_vec().unwrap()
}

#[test]
fn interleaved_int8_needs_format_7_and_reads_as_its_row_major_twin() {
    let b = import_fixture("small_lstm", Quant::Int8);
    let rows4 = Blob::from_bytes(&b).unwrap();
    let twin_bytes = with_row_major_int8(&b);
    let twin = Blob::from_bytes(&twin_bytes).unwrap();
    let (mut a, mut z) = (Vec::new(), Vec::new());
    each_matrix(&mut rows4.clone(), &mut |t| a.push(*t));
    each_matrix(&mut twin.clone(), &mut |t| z.push(*t));
    let interleaved = a
        .iter()
        .filter(|t| matches!(t.data, TensorData::I8Rows4 { .. }))
        .count();
    assert!(interleaved >= 8, "{interleaved} interleaved matrices");
    for (x, y) in a.iter().zip(&z) {
        let n = x.numel().unwrap();
        assert!(
            (0..n).all(|i| x.get(i) == y.get(i)),
            "{}x{}",
            x.rows,
            x.cols
        );
        assert_eq!(x.get(n), None);
    }
    let mut old = rows4.clone();
    old.version = 6;
    assert_eq!(
        old.to_vec().unwrap_err(),
        Error::BadTensor("a blob before version 7 cannot hold interleaved int8 matrices")
    );
}

#[test]
fn valid_blob_round_trips() {
    let b = blob();
    let decoded = Blob::from_bytes(&b).unwrap();
    assert_eq!(
        decoded.to_vec().unwrap(),
        b,
        "decode -> encode is the identity"
    );
    assert_eq!(decoded.dims.flow_steps, 4);
}

#[test]
fn truncated_blobs_are_errors() {
    let b = blob();
    // Every length from 0 up to a few KB, then a spread over the rest.
    let lens = (0..4096).chain((4096..b.len()).step_by(997));
    for n in lens {
        assert!(
            Model::from_bytes(&b[..n]).is_err(),
            "truncated to {n} bytes was accepted"
        );
    }
}

#[test]
fn wrong_magic_and_version() {
    let mut b = blob();
    b[0] ^= 0xFF;
    assert_eq!(Blob::from_bytes(&b).unwrap_err(), Error::BadMagic);
    let mut b = blob();
    b[4] = 8; // version varint
    assert_eq!(
        Blob::from_bytes(&b).unwrap_err(),
        Error::UnsupportedVersion(8)
    );
}

#[test]
fn bit_flips_are_detected() {
    let b = blob();
    let mut rng = Pcg32::new(5);
    for _ in 0..300 {
        let mut m = b.clone();
        let i = rng.next_u32() as usize % m.len();
        m[i] ^= 1 << (rng.next_u32() % 8);
        assert!(Model::from_bytes(&m).is_err(), "flip at byte {i} accepted");
    }
}

#[test]
fn damaged_bodies_with_a_valid_crc_never_panic() {
    // With the checksum recomputed, damage reaches postcard and validation.
    let b = blob();
    let body = &b[..b.len() - 4];
    let mut rng = Pcg32::new(11);
    let mut header_rejected = 0;
    for round in 0..400 {
        let mut m = body.to_vec();
        let truncated = round % 2 == 1;
        if truncated {
            let cut = rng.next_u32() as usize % m.len();
            m.truncate(cut);
        } else {
            // header region: dimensions and lengths live here
            for _ in 0..3 {
                let i = rng.next_u32() as usize % 200.min(m.len());
                m[i] = rng.next_u32() as u8;
            }
        }
        let crc = crc32(&m);
        m.extend_from_slice(&crc.to_le_bytes());
        let rejected = Model::from_bytes(&m).is_err();
        // Every truncation must fail, even with a matching checksum: the body is incomplete.
        assert!(
            !truncated || rejected,
            "round {round}: a body cut to {} bytes was accepted",
            m.len() - 4
        );
        header_rejected += usize::from(!truncated && rejected);
    }
    // Header damage mostly fails; a changed byte in a name or a note can stay valid.
    assert!(
        header_rejected >= 50,
        "only {header_rejected} of 200 damaged headers were rejected"
    );
}

/// `blob` encoded as format `version`.
fn as_version(blob: &Blob<'_>, version: u16) -> Vec<u8> {
    let mut b = blob.clone();
    b.version = version;
    b.to_vec().unwrap()
}

/// Every tensor payload of a decoded blob, in a fixed order.
fn payloads<'a>(b: &Blob<'a>) -> Vec<&'a [u8]> {
    use stylegestures_weights::{Tensor, TensorData};
    let mut tensors: Vec<&Tensor<'a>> = vec![
        &b.scalers.pose_mean,
        &b.scalers.pose_std,
        &b.scalers.control_mean,
        &b.scalers.control_std,
        &b.scalers.silence,
    ];
    for s in &b.steps {
        tensors.extend([&s.inverse, &s.inverse_bias, &s.out_w, &s.out_b]);
        for l in &s.layers {
            tensors.extend([&l.w_ih, &l.w_hh, &l.b_ih, &l.b_hh]);
        }
        if let Some(f) = &s.forward {
            tensors.extend([&f.actnorm_bias, &f.actnorm_logs, &f.weight]);
        }
    }
    if let Some(sk) = &b.skeleton {
        tensors.push(&sk.constant_frame);
    }
    tensors
        .into_iter()
        .flat_map(|t| match t.data {
            TensorData::F32(d) | TensorData::F16(d) => vec![d],
            TensorData::I8 { scales, values } | TensorData::I8Rows4 { scales, values } => {
                vec![scales, values]
            }
        })
        .collect()
}

#[test]
fn version_5_and_later_payloads_are_aligned_and_hold_the_same_tensors() {
    for quant in [Quant::F32, Quant::F16, Quant::Int8] {
        let b = with_row_major_int8(&import_fixture("small_lstm", quant));
        let decoded = Blob::from_bytes(&b).unwrap();
        assert_eq!(decoded.version, stylegestures_weights::FORMAT_VERSION);
        let base = b.as_ptr() as usize;
        let all = payloads(&decoded);
        assert!(all.len() > 40, "{quant:?}: {} payloads", all.len());
        for (i, p) in all.iter().enumerate() {
            let offset = p.as_ptr() as usize - base;
            assert_eq!(
                offset % stylegestures_weights::PAYLOAD_ALIGN,
                0,
                "{quant:?}: payload {i} at {offset}"
            );
        }
        // The same model as format 4 (unaligned): the same tensors, 64 bytes more per payload.
        let v4 = as_version(&decoded, 4);
        let old = Blob::from_bytes(&v4).unwrap();
        assert_eq!(payloads(&old), all, "{quant:?}");
        let mut same = old.clone();
        same.version = stylegestures_weights::FORMAT_VERSION;
        assert_eq!(same, decoded, "{quant:?}");
        assert!(
            b.len() >= v4.len() + 64 * all.len(),
            "{quant:?}: {} against {}",
            b.len(),
            v4.len()
        );
    }
}

#[test]
fn damaged_alignment_padding_is_refused() {
    let b = blob();
    let decoded = Blob::from_bytes(&b).unwrap();
    // The first payload (pose_mean, f32): stored as varint(len + 64), p, p zero bytes, data.
    let data = payloads(&decoded)[0];
    let at = data.as_ptr() as usize - b.as_ptr() as usize;
    let stored_len = data.len() + 64;
    let varint = [(stored_len as u8 & 0x7F) | 0x80, (stored_len >> 7) as u8];
    assert!((128..1 << 14).contains(&stored_len), "a two-byte length");
    let p = (0..64usize)
        .find(|&p| b[at - 1 - p] as usize == p && b[at - 3 - p..at - 1 - p] == varint)
        .expect("the padding byte");
    for (bad, what) in [
        (64u8, "padding byte out of range"),
        (255, "padding byte out of range"),
    ] {
        let mut m = b.clone();
        m[at - 1 - p] = bad;
        fix_crc(&mut m);
        assert_eq!(
            Blob::from_bytes(&m).unwrap_err(),
            Error::BadPayload(what),
            "p = {bad}"
        );
    }
    // A filler byte that is not zero (one model, one encoding).
    let filler = if p > 0 { at - 1 } else { at + data.len() };
    let mut m = b.clone();
    m[filler] = 1;
    fix_crc(&mut m);
    assert_eq!(
        Blob::from_bytes(&m).unwrap_err(),
        Error::BadPayload("non-zero filler")
    );
    // A padding byte one off: the data would start one byte early or late.
    for shifted in [p.wrapping_sub(1), p + 1].into_iter().filter(|&q| q < 64) {
        let mut m = b.clone();
        m[at - 1 - p] = shifted as u8;
        fix_crc(&mut m);
        assert_eq!(
            Blob::from_bytes(&m).unwrap_err(),
            Error::BadPayload("not aligned to 64 bytes"),
            "p = {shifted}"
        );
    }
}

/// Rewrites the trailing CRC-32 of a blob after its body was changed.
fn fix_crc(m: &mut [u8]) {
    let body = m.len() - 4;
    let crc = crc32(&m[..body]);
    m[body..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn no_past_poses_is_refused() {
    // seqlen 0 once passed validation and then panicked in synthesis. The encoder refuses it
    // too, so write it into the bytes: postcard puts the 4 magic bytes, then one varint byte
    // each for version, pose_dim, control_dim, and then seqlen.
    let b = blob();
    let mut decoded = Blob::from_bytes(&b).unwrap();
    decoded.dims.seqlen = 0;
    assert!(decoded.to_vec().is_err(), "the encoder validates");
    const SEQLEN_BYTE: usize = 7;
    assert_eq!(
        b[SEQLEN_BYTE] as u16,
        Blob::from_bytes(&b).unwrap().dims.seqlen
    );
    let mut m = b.clone();
    m[SEQLEN_BYTE] = 0;
    fix_crc(&mut m);
    assert_eq!(
        Model::from_bytes(&m).err(),
        Some(stylegestures_runtime::Error::Weights(Error::BadDimensions(
            "seqlen must be at least 1"
        )))
    );
}

#[test]
fn non_finite_weights_are_refused() {
    let b = blob();
    // Where step 0's coupling bias (f32) lies in the file.
    let (offset, len) = {
        let decoded = Blob::from_bytes(&b).unwrap();
        let stylegestures_weights::TensorData::F32(bytes) = decoded.steps[0].out_b.data else {
            panic!("vectors are f32")
        };
        (bytes.as_ptr() as usize - b.as_ptr() as usize, bytes.len())
    };
    for bad in [f32::NAN, f32::INFINITY] {
        let mut m = b.clone();
        m[offset + len - 4..offset + len].copy_from_slice(&bad.to_le_bytes());
        fix_crc(&mut m);
        assert_eq!(
            Model::from_bytes(&m).err(),
            Some(stylegestures_runtime::Error::Weights(Error::BadTensor(
                "a coupling out_b holds NaN or infinity"
            ))),
            "{bad}"
        );
    }
}

/// The blob re-encoded with a default temperature of `t` (bypassing the encoder's check).
fn with_temperature_bytes(t: f32) -> Vec<u8> {
    // Version 2's section: the temperature (f32, 4 bytes), then the coupling scale (the
    // sigmoid: one varint byte, 0); then version 3's: no style channel (None: one byte, 0);
    // then version 4's: no root motion (None: one byte, 0); then version 6's: no start pose
    // (None: one byte, 0); then the CRC.
    let mut m = blob();
    assert_eq!(m[m.len() - 5], 0, "the fixture has no start pose");
    assert_eq!(m[m.len() - 6], 0, "the fixture has no root motion");
    assert_eq!(m[m.len() - 7], 0, "the fixture has no style channel");
    assert_eq!(
        m[m.len() - 8],
        0,
        "the fixture's coupling scale is the sigmoid"
    );
    let at = m.len() - 12;
    m[at..at + 4].copy_from_slice(&t.to_le_bytes());
    fix_crc(&mut m);
    m
}

#[test]
fn version_1_blobs_still_load_with_temperature_1() {
    let b = blob();
    let mut decoded = Blob::from_bytes(&b).unwrap();
    decoded.synthesis.temperature = 0.4;
    let v4 = as_version(&decoded, 4);
    decoded.version = 1;
    let v1 = decoded.to_vec().unwrap();
    assert_eq!(
        v1.len(),
        v4.len() - 7,
        "version 1 has no version-2, -3 or -4 section"
    );
    let back = Blob::from_bytes(&v1).unwrap();
    assert_eq!(back.version, 1);
    assert_eq!(back.synthesis.temperature, 1.0);
    assert_eq!(Model::from_bytes(&v1).unwrap().default_temperature(), 1.0);
}

#[test]
fn version_2_blobs_still_load_without_a_style_channel() {
    let b = blob();
    let mut decoded = Blob::from_bytes(&b).unwrap();
    let v4 = as_version(&decoded, 4);
    decoded.version = 2;
    let v2 = decoded.to_vec().unwrap();
    assert_eq!(
        v2.len(),
        v4.len() - 2,
        "version 2 has no version-3 or -4 section"
    );
    let back = Blob::from_bytes(&v2).unwrap();
    assert_eq!((back.version, back.style), (2, None));
    // A version-2 blob cannot claim a style channel.
    let mut styled = back.clone();
    styled.style = Some(stylegestures_weights::StyleChannel {
        kind: stylegestures_weights::StyleKind::Height,
        quantiles: None,
    });
    assert_eq!(
        styled.to_vec().unwrap_err(),
        Error::BadStyle("a blob before version 3 cannot hold a style channel")
    );
}

#[test]
fn version_3_blobs_still_load_without_root_motion() {
    let b = blob();
    let mut decoded = Blob::from_bytes(&b).unwrap();
    let v4 = as_version(&decoded, 4);
    decoded.version = 3;
    let v3 = decoded.to_vec().unwrap();
    assert_eq!(v3.len(), v4.len() - 1, "version 3 has no version-4 section");
    let back = Blob::from_bytes(&v3).unwrap();
    assert_eq!((back.version, back.root), (3, None));
    let root = stylegestures_weights::RootMotion {
        joint: 0,
        offset: 0,
        velocity: 3,
    };
    let mut rooted = back.clone();
    rooted.root = Some(root);
    assert_eq!(
        rooted.to_vec().unwrap_err(),
        Error::BadRoot("a blob before version 4 cannot hold root motion")
    );
}

/// Root motion must name the skeleton's features exactly: six after the joints' maps.
#[test]
fn root_motion_that_does_not_fit_the_pose_is_refused() {
    use stylegestures_weights::RootMotion;
    let b = blob();
    let decoded = Blob::from_bytes(&b).unwrap();
    let mut no_skeleton = decoded.clone();
    no_skeleton.skeleton = None;
    no_skeleton.root = Some(RootMotion {
        joint: 0,
        offset: 0,
        velocity: 3,
    });
    assert_eq!(
        no_skeleton.to_vec().unwrap_err(),
        Error::BadRoot("root motion needs a skeleton")
    );
    // A skeleton whose joints take all D features leaves no room for the six.
    let d = decoded.dims.pose_dim as usize;
    let names: Vec<String> = (0..d / 3).map(|i| format!("J{i}")).collect();
    let joints = names.join("\n");
    let frame = stylegestures_weights::OwnedTensor::vector(&[0.0; 6]).unwrap();
    let mut skel = decoded.clone();
    skel.skeleton = Some(stylegestures_weights::Skeleton {
        hierarchy: "HIERARCHY",
        frame_time: 0.05,
        constant_frame: frame.view(),
        pose_joints: &joints,
    });
    skel.root = Some(RootMotion {
        joint: 0,
        offset: d as u16,
        velocity: d as u16 + 3,
    });
    assert_eq!(
        skel.to_vec().unwrap_err(),
        Error::BadRoot("with root motion, D must be 3 per pose joint plus 6")
    );
    // Two fewer joints: the six fit, but must be the features after the joints.
    let fewer = names[..d / 3 - 2].join("\n");
    let mut skel2 = skel.clone();
    if let Some(sk) = skel2.skeleton.as_mut() {
        sk.pose_joints = &fewer;
    }
    let j = d - 6;
    for (offset, velocity, ok) in [
        (j, j + 3, true),
        (j + 3, j, true),
        (j - 3, j, false),
        (j, j, false),
    ] {
        skel2.root = Some(RootMotion {
            joint: 0,
            offset: offset as u16,
            velocity: velocity as u16,
        });
        let r = skel2.to_vec();
        assert_eq!(r.is_ok(), ok, "offset {offset}, velocity {velocity}: {r:?}");
    }
    skel2.root = Some(RootMotion {
        joint: (d / 3 - 2) as u16,
        offset: j as u16,
        velocity: j as u16 + 3,
    });
    assert_eq!(
        skel2.to_vec().unwrap_err(),
        Error::BadRoot("the root joint must be one of pose_joints")
    );
}

#[test]
fn default_temperature_is_stored_and_used() {
    let m = with_temperature_bytes(0.35);
    let model = Model::from_bytes(&m).unwrap();
    assert_eq!(model.default_temperature(), 0.35);
    assert_eq!(
        Blob::from_bytes(&m).unwrap().to_vec().unwrap(),
        m,
        "decode -> encode keeps it"
    );
    let mut arena = vec![0f32; model.arena_len()];
    let synth = stylegestures_runtime::Synthesizer::new(&model, &mut arena, 0).unwrap();
    assert_eq!(synth.temperature(), 0.35, "a synthesizer starts at it");
}

#[test]
fn bad_default_temperatures_are_refused() {
    let expected = Error::BadSynthesisDefaults("temperature must be finite and in 0..=4");
    let b = blob();
    for bad in [f32::NAN, f32::INFINITY, -0.5, 4.5] {
        assert_eq!(
            Blob::from_bytes(&with_temperature_bytes(bad)).unwrap_err(),
            expected,
            "{bad}"
        );
        let mut decoded = Blob::from_bytes(&b).unwrap();
        decoded.synthesis.temperature = bad;
        assert_eq!(decoded.to_vec().unwrap_err(), expected, "encoder, {bad}");
    }
}
