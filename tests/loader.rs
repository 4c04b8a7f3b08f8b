//! The blob loader rejects every kind of damage with an error, never a panic.

mod common;
use common::*;
use stylegestures::export::Quant;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_runtime::Model;
use stylegestures_weights::{crc32, Blob, Error};

fn blob() -> Vec<u8> {
    import_fixture("small_gru", Quant::Int8)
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
    b[4] = 7; // version varint
    assert_eq!(
        Blob::from_bytes(&b).unwrap_err(),
        Error::UnsupportedVersion(7)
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
    let mut rejected = 0;
    for round in 0..400 {
        let mut m = body.to_vec();
        if round % 2 == 0 {
            // header region: dimensions and lengths live here
            for _ in 0..3 {
                let i = rng.next_u32() as usize % 200.min(m.len());
                m[i] = rng.next_u32() as u8;
            }
        } else {
            let cut = rng.next_u32() as usize % m.len();
            m.truncate(cut);
        }
        let crc = crc32(&m);
        m.extend_from_slice(&crc.to_le_bytes());
        if Model::from_bytes(&m).is_err() {
            rejected += 1;
        }
    }
    // All 200 truncations must fail; header damage mostly does (a changed name can stay valid).
    assert!(
        rejected >= 250,
        "only {rejected} of 400 damaged blobs were rejected"
    );
}
