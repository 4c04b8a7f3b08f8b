//! The GENEA measures (`stylegestures evaluate GENERATED.bvh --reference REF`) on constructed
//! motions whose values are known in closed form: the discrete differences of a sine, speeds
//! in known bins, a linear map's canonical correlation, beats at known times, and a 60 fps
//! reference compared at 20 fps.

mod common;
use common::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use stylegestures::motion::genea::{
    beat_consistency, cca_chance_level, compare, first_canonical_correlation, hand_beats,
};

/// A two-joint BVH (Hips with position channels, a RightHand 10 units above it, no rotation)
/// whose root x is `x(frame)`, at `fps`.
fn bvh_text(frames: usize, fps: f64, x: impl Fn(usize) -> f64) -> String {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n  \
         JOINT RightHand\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    \
         End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\n",
    );
    s.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: {}\n",
        1.0 / fps
    ));
    for f in 0..frames {
        s.push_str(&format!("{} 0 0 0 0 0\n", x(f)));
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_sine_has_the_closed_form_acceleration_and_jerk() {
    // x = A sin(w t): the n-th difference is (2 sin(w dt / 2))^n A sin(w (t + n dt / 2) + n pi / 2).
    let (fps, frames, a, w) = (20.0, 200, 30.0, 2.0 * PI * 0.7);
    let dt = 1.0 / fps;
    let x = |f: usize| a * (w * f as f64 * dt).sin();
    let dir = tempfile::tempdir().unwrap();
    let g = write(dir.path(), "g.bvh", &bvh_text(frames, fps, x));
    let r = compare(std::slice::from_ref(&g), std::slice::from_ref(&g), &[]).unwrap();
    let k = 2.0 * (w * dt / 2.0).sin();
    let mean_abs = |n: usize| -> f64 {
        (0..frames - n)
            .map(|t| {
                (w * (t as f64 + n as f64 / 2.0) * dt + n as f64 * PI / 2.0)
                    .sin()
                    .abs()
            })
            .sum::<f64>()
            / (frames - n) as f64
    };
    let accel = k.powi(2) * a * mean_abs(2) * fps.powi(2);
    let jerk = k.powi(3) * a * mean_abs(3) * fps.powi(3);
    // Both joints move with the root, so the mean over joints is the root's.
    let rel = |got: f64, want: f64| ((got - want) / want).abs();
    assert!(
        rel(r.acceleration[0].mean, accel) < 1e-9,
        "{} vs {accel}",
        r.acceleration[0].mean
    );
    assert!(
        rel(r.jerk[0].mean, jerk) < 1e-9,
        "{} vs {jerk}",
        r.jerk[0].mean
    );
    assert_eq!(r.jerk[0].std, 0.0, "one file: no spread");
    // sqrt(1 - sum p): the sum's rounding (1e-16) becomes 1e-8 under the root.
    assert!(r.speed_hellinger < 1e-6, "a motion against itself");
    let cca = r.cca.expect("same length: CCA").mean;
    assert!(
        (cca - 1.0).abs() < 1e-6,
        "a motion against itself: CCA {cca}"
    );
}

/// Two 40-frame motions at 20 fps moving at 3.5 units/s and 20.2 units/s (bins 3 and 20).
fn slow_and_fast(dir: &Path) -> (PathBuf, PathBuf) {
    let fps = 20.0;
    (
        write(
            dir,
            "slow.bvh",
            &bvh_text(40, fps, |f| 3.5 * f as f64 / fps),
        ),
        write(
            dir,
            "fast.bvh",
            &bvh_text(40, fps, |f| 20.2 * f as f64 / fps),
        ),
    )
}

#[test]
fn speeds_fall_in_their_bins_and_disjoint_histograms_are_1_apart() {
    let dir = tempfile::tempdir().unwrap();
    let fps = 20.0;
    let (slow, fast) = slow_and_fast(dir.path());
    let r = compare(std::slice::from_ref(&slow), &[fast], &[]).unwrap();
    let h = &r.speed_histogram_generated;
    assert_eq!(h.len(), 50);
    assert!(
        (h[3] - 1.0).abs() < 1e-12,
        "every joint at 3.5 units/s: {h:?}"
    );
    assert!((r.speed_histogram_reference[20] - 1.0).abs() < 1e-12);
    assert!(
        (r.speed_hellinger - 1.0).abs() < 1e-12,
        "disjoint: {}",
        r.speed_hellinger
    );
    assert!(r
        .joint_speed_hellinger
        .iter()
        .all(|(_, d)| (d - 1.0).abs() < 1e-12));
    // Half the frames slow, half fast, against all slow: sqrt(1 - sqrt(1/2)).
    let half = write(
        dir.path(),
        "half.bvh",
        &bvh_text(41, fps, |f| {
            if f <= 20 {
                3.5 * f as f64 / fps
            } else {
                3.5 + 20.2 * (f - 20) as f64 / fps
            }
        }),
    );
    let r = compare(&[half], &[slow], &[]).unwrap();
    let want = (1.0 - 0.5f64.sqrt()).sqrt();
    assert!(
        (r.speed_hellinger - want).abs() < 1e-12,
        "{} vs {want}",
        r.speed_hellinger
    );
}

#[test]
fn canonical_correlation_of_a_linear_map_is_1_and_of_independent_noise_is_small() {
    let mut rng = stylegestures_runtime::rng::Pcg32::new(5);
    let mut spare = None;
    let n = 2000;
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..3).map(|_| rng.normal(&mut spare) as f64).collect())
        .collect();
    // y = M x + c, with an invertible M: a combination of y matches any of x exactly.
    let y: Vec<Vec<f64>> = x
        .iter()
        .map(|v| {
            vec![
                2.0 * v[0] - v[1] + 4.0,
                0.5 * v[1] + v[2],
                v[0] + v[2] - 1.0,
                7.0,
            ]
        })
        .collect();
    let c = first_canonical_correlation(&x, &y).unwrap();
    assert!((c - 1.0).abs() < 1e-6, "linear map: {c}");
    let z: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..3).map(|_| rng.normal(&mut spare) as f64).collect())
        .collect();
    let c = first_canonical_correlation(&x, &z).unwrap();
    // For independent 3-d Gaussians the largest sample canonical correlation is about
    // (sqrt(3) + sqrt(3)) / sqrt(n) = 0.077 at n = 2000 (Wachter's edge, which
    // cca_chance_level gives); 0.15 is twice that.
    let chance = cca_chance_level(n, 3, 3).unwrap();
    assert!((chance - 2.0 * (0.0015f64 * 0.9985).sqrt()).abs() < 1e-12);
    assert!(
        c < 2.0 * chance,
        "independent noise: {c} (chance {chance:.3})"
    );
    // With no more frames than features on both sides, any two series correlate fully.
    assert!(cca_chance_level(6, 3, 3).is_none());
    let few = first_canonical_correlation(&x[..6], &z[..6]).unwrap();
    assert!(few > 0.999, "6 frames of 3 + 3 independent features: {few}");
    assert!(
        first_canonical_correlation(&x, &z[..10]).is_none(),
        "lengths differ"
    );
}

#[test]
fn beats_follow_strokes_and_consistency_is_a_gaussian_of_the_distance() {
    // A hand that moves in strokes of 0.5 s at 20 fps: speed |sin| over each stroke, so the
    // speed minima (the beats) are at the stroke ends, frames 10, 20, 30, ...
    let fps = 20.0;
    let pos: Vec<Vec<glam::DVec3>> = (0..61)
        .scan(0.0, |x, f| {
            *x += (f as f64 * PI / 10.0).sin().abs();
            Some(vec![glam::DVec3::new(*x, 0.0, 0.0)])
        })
        .collect();
    let beats = hand_beats(&pos, &[0], fps);
    assert_eq!(
        beats,
        vec![9, 19, 29, 39, 49],
        "the steps from frames 9, 19, ... are 0"
    );
    // On the beats: 1; 0.3 s off (one sigma): exp(-1/2).
    assert!((beat_consistency(&[1.0, 2.0], &[1.0, 2.0], 0.3) - 1.0).abs() < 1e-12);
    let off = beat_consistency(&[1.0, 2.3], &[1.0, 2.0, 5.0], 0.3);
    assert!((off - (1.0 + (-0.5f64).exp()) / 2.0).abs() < 1e-12);
    assert_eq!(beat_consistency(&[1.0], &[], 0.3), 0.0);
    // A still hand has no beats.
    let still = vec![vec![glam::DVec3::ZERO]; 30];
    assert!(hand_beats(&still, &[0], fps).is_empty());
}

#[test]
fn a_60_fps_reference_is_compared_at_20_fps_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let x = |t: f64| 12.0 * (2.0 * PI * 0.4 * t).sin();
    let g = write(
        dir.path(),
        "g.bvh",
        &bvh_text(100, 20.0, |f| x(f as f64 / 20.0)),
    );
    let r60 = write(
        dir.path(),
        "r60.bvh",
        &bvh_text(300, 60.0, |f| x(f as f64 / 60.0)),
    );
    let r20 = write(
        dir.path(),
        "r20.bvh",
        &bvh_text(100, 20.0, |f| x(f as f64 / 20.0)),
    );
    // Two references at one other rate: one note for both.
    let two = compare(&[g.clone(), g.clone()], &[r60.clone(), r60.clone()], &[]).unwrap();
    let rate_notes: Vec<&String> = two.notes.iter().filter(|n| n.contains("fps")).collect();
    assert!(
        rate_notes.len() == 1 && rate_notes[0].starts_with("2 files ("),
        "{:?}",
        two.notes
    );
    let a = compare(std::slice::from_ref(&g), &[r60], &[]).unwrap();
    let b = compare(&[g], &[r20], &[]).unwrap();
    assert!(
        a.notes
            .iter()
            .any(|n| n.contains("60.000 fps decimated to 20.000")),
        "{:?}",
        a.notes
    );
    assert!(
        b.notes.iter().all(|n| !n.contains("fps")),
        "one rate, nothing brought to another: {:?}",
        b.notes
    );
    assert_eq!(a.jerk[1].mean, b.jerk[1].mean);
    assert_eq!(a.speed_hellinger, b.speed_hellinger);
    assert!(a.speed_hellinger < 1e-6, "the same motion at both rates");
}

#[test]
fn the_cli_prints_the_measures_and_refuses_a_lonely_reference() {
    let dir = tempfile::tempdir().unwrap();
    let g = write(
        dir.path(),
        "g.bvh",
        &bvh_text(60, 20.0, |f| (f as f64 * 0.3).sin()),
    );
    let text = run_ok(exe().arg("evaluate").arg(&g).arg("--reference").arg(&g));
    for k in ["jerk", "acceleration", "speed Hellinger", "CCA"] {
        assert!(text.contains(k), "{k}: {text}");
    }
    let json = run_ok(
        exe()
            .arg("evaluate")
            .arg(&g)
            .arg("--reference")
            .arg(dir.path())
            .arg("--json"),
    );
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["speed_hellinger"].as_f64().unwrap() < 1e-6);
    // 60 frames of 2 joints (6 position features a side): CCA, with its chance level.
    assert!(v["notes"][0]
        .as_str()
        .unwrap()
        .contains("independent motion would give about 0.60"));
    // 10 frames of 6 + 6 features: CCA would be 1 for any motion, so it is left out.
    let short = write(
        dir.path(),
        "short.bvh",
        &bvh_text(10, 20.0, |f| (f as f64).sin()),
    );
    let json = run_ok(
        exe()
            .arg("evaluate")
            .arg(&short)
            .arg("--reference")
            .arg(&short)
            .arg("--json"),
    );
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["cca"].is_null(), "{v}");
    assert!(
        v["notes"][0]
            .as_str()
            .unwrap()
            .contains("CCA left out for 10-frame files"),
        "{v}"
    );
    let out = exe()
        .arg("evaluate")
        .arg("--reference")
        .arg(&g)
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn plot_draws_each_histogram_where_its_speeds_are() {
    let dir = tempfile::tempdir().unwrap();
    // Generated at 3.5 units/s (bin 3), reference at 20.2 units/s (bin 20): disjoint.
    let (slow, fast) = slow_and_fast(dir.path());
    let plot = |out: &Path| {
        run_ok(
            exe()
                .arg("evaluate")
                .arg(&slow)
                .arg("--reference")
                .arg(&fast)
                .arg("--plot")
                .arg(out),
        )
    };
    let png_path = dir.path().join("speeds.png");
    plot(&png_path);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png_path).unwrap(),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    // Two joints: the pooled chart (420 px) and one row of per-joint charts (200 px).
    assert_eq!((info.width, info.height), (1200, 620));
    // Mean column of the generated (red) and the reference (blue) ink in the upper half of
    // the pooled chart, where only the bins holding every frame reach (at share 1).
    let mean_column = |want: fn(u8, u8, u8) -> bool| {
        let (mut sum, mut n) = (0usize, 0usize);
        for y in 0..210usize {
            for x in 0..1200usize {
                let p = &buf[(y * 1200 + x) * 3..][..3];
                if want(p[0], p[1], p[2]) {
                    sum += x;
                    n += 1;
                }
            }
        }
        assert!(n > 50, "ink drawn ({n} pixels)");
        sum as f64 / n as f64
    };
    let red = mean_column(|r, g, b| r > 150 && g < 100 && b < 100);
    let blue = mean_column(|r, g, b| b > 120 && r < 90 && g > 70 && g < 170);
    // The x axis spans 50 bins over about 1100 px: bins 3 and 20 are ~370 px apart.
    assert!(
        blue - red > 250.0,
        "generated ink at x {red:.0}, reference at x {blue:.0}"
    );

    let svg_path = dir.path().join("speeds.svg");
    plot(&svg_path);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    for text in [
        "Hellinger distance 1.000",
        "Hips (1.000)",
        "RightHand (1.000)",
        "generated",
        "reference",
    ] {
        assert!(svg.contains(text), "{text} in the SVG");
    }

    let out = exe()
        .arg("evaluate")
        .arg(&slow)
        .arg("--reference")
        .arg(&fast)
        .arg("--plot")
        .arg(dir.path().join("speeds.txt"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("speeds.txt") && err.contains(".png or .svg"),
        "{err}"
    );
}

/// The root's path and the feet's heights, on a closed form: a root that walks 0.5 units a
/// frame along a line 3-4-5 (so 0.3 in x, 0.4 in z) while a foot bobs between 1 and 3.
#[test]
fn floor_measures_have_the_closed_form_step_travel_and_foot_range() {
    use glam::DVec3;
    use stylegestures::motion::genea::floor_measures;
    let fps = 20.0;
    let positions: Vec<Vec<DVec3>> = (0..201)
        .map(|f| {
            let t = f as f64;
            let root = DVec3::new(0.3 * t, 90.0 + (0.1 * t).sin(), 0.4 * t);
            let foot = DVec3::new(0.3 * t, 2.0 + (0.2 * t).sin(), 0.4 * t);
            vec![root, foot]
        })
        .collect();
    let m = floor_measures(&positions, 0, &[1], fps).expect("measures");
    assert!((m.largest_root_step - 0.5).abs() < 1e-12);
    // 200 frames of 0.5 in 10 s: 100 units, 600 a minute.
    assert!((m.travel_per_minute - 600.0).abs() < 1e-9);
    assert!(m.foot_height[0] >= 1.0 && m.foot_height[0] < 1.0 + 1e-3);
    assert!(m.foot_height[1] <= 3.0 && m.foot_height[1] > 3.0 - 1e-3);
    // The foot is never more than 2 above its lowest point, so always on the floor, and it
    // moves 0.5 a frame with the root: 10 units/s of skate over any half second.
    assert!((m.foot_skate - 10.0).abs() < 1e-9, "{}", m.foot_skate);
    assert!(floor_measures(&positions, 0, &[], fps).is_none(), "no feet");
}
