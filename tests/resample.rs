//! Motion at another frame rate (issue: today's datasets are 30 or 120 fps): constructed
//! motions of known trajectory come out on that trajectory at the new rate.

use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::pose::decimate;
use stylegestures::motion::resample::resample;

/// Root with X position and ZXY rotation channels, one child with ZXY rotations, `frames` at
/// `fps`: root x = 12 t, child Z angle = 170 + 50 t degrees (crossing 180 after 0.2 s), child X
/// angle = 10 (constant), everything else 0.
fn motion(frames: usize, fps: f64) -> Bvh {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 4 Xposition Zrotation Xrotation Yrotation\n\
         JOINT Arm\n{\nOFFSET 0 10 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 5 0\n}\n}\n}\n",
    );
    s.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: {}\n",
        1.0 / fps
    ));
    for f in 0..frames {
        let t = f as f64 / fps;
        let z = 170.0 + 50.0 * t;
        // The file holds the angle wrapped into (-180, 180], as exporters write it.
        let wrapped = if z > 180.0 { z - 360.0 } else { z };
        s.push_str(&format!("{} 0 0 0 {wrapped} 10 0\n", 12.0 * t));
    }
    Bvh::parse(&s).unwrap()
}

#[test]
fn thirty_fps_to_twenty_follows_the_trajectory() {
    let src = motion(61, 30.0); // 2 s
    let out = resample(&src, 20.0).unwrap();
    assert!((out.fps() - 20.0).abs() < 1e-9);
    assert_eq!(out.frames(), 41, "2 s at 20 fps, both ends included");
    for f in 0..out.frames() {
        let t = f as f64 / 20.0;
        let row = out.frame(f);
        assert!(
            (row[0] - 12.0 * t).abs() < 1e-9,
            "frame {f}: x {} vs {}",
            row[0],
            12.0 * t
        );
        // One axis turning at a constant rate: slerp is exact; unwrapped against the frame
        // before, so past 180 it goes on to 270 instead of jumping to -90.
        let z = row[4];
        let want = 170.0 + 50.0 * t;
        assert!((z - want).abs() < 1e-6, "frame {f}: Z {z} vs {want}");
        assert!((row[5] - 10.0).abs() < 1e-6, "frame {f}: X {}", row[5]);
        if f > 0 {
            assert!(
                (row[4] - out.frame(f - 1)[4]).abs() < 5.0,
                "frame {f}: a jump"
            );
        }
    }
}

#[test]
fn integer_ratios_are_plain_decimation() {
    let src = motion(121, 60.0);
    let a = resample(&src, 20.0).unwrap();
    let b = decimate(&src, 20.0).unwrap();
    assert_eq!(a.motion, b.motion);
    let up = resample(&motion(21, 20.0), 30.0).unwrap();
    assert_eq!(up.frames(), 31, "up-sampling interpolates too");
    assert!((up.frame(3)[0] - 12.0 * 0.1).abs() < 1e-9);
    assert!(resample(&src, 0.0).is_err());
}
