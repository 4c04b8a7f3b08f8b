//! `view`: the page it writes plays in a real headless Chromium (WebGL by SwiftShader) without
//! console errors, its own in-page check finds the BVH's bones and duration, a screenshot has
//! the skeleton in it, and the BVH and speech embedded in the page are the inputs.

mod common;
use base64::Engine as _;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use stylegestures::motion::bvh::Bvh;

fn speech_wav() -> PathBuf {
    root().join("examples/speech.wav")
}

/// `synth` of the README's speech, then `view` of it with the speech: (dir, bvh, page).
fn synth_and_view() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let (bvh, page) = (dir.path().join("g.bvh"), dir.path().join("g.html"));
    run_ok(exe().arg("synth").arg(speech_wav()).arg("-o").arg(&bvh));
    run_ok(
        exe()
            .arg("view")
            .arg(&bvh)
            .arg("--audio")
            .arg(speech_wav())
            .arg("-o")
            .arg(&page),
    );
    (dir, bvh, page)
}

/// Headless Chromium on `page` with `args` (Debian package chromium; scripts/test installs it).
fn chromium(page: &Path, args: &[&str]) -> std::process::Output {
    Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-dev-shm-usage",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--hide-scrollbars",
            "--window-size=640,480",
        ])
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium (Debian package chromium; scripts/test installs it)")
}

/// Bones three.js's BVHLoader makes: one per joint and one per end site.
fn bones(bvh: &Bvh) -> usize {
    bvh.joints.len() + bvh.joints.iter().filter(|j| j.end_site.is_some()).count()
}

#[test]
fn page_plays_in_headless_chromium_and_checks_itself() {
    let (_dir, bvh_path, page) = synth_and_view();
    let out = chromium(&page, &["--dump-dom", "--virtual-time-budget=2000"]);
    let dom = String::from_utf8_lossy(&out.stdout);
    assert!(
        dom.contains(r#"data-ready="1""#),
        "the player started: {dom:.2000}"
    );
    let start = dom
        .find(r#"<pre id="report" hidden="">"#)
        .expect("the report element");
    let json = &dom[start..];
    let json = &json[json.find('>').unwrap() + 1..json.find("</pre>").unwrap()];
    let report: serde_json::Value = serde_json::from_str(json).unwrap();
    assert_eq!(
        report["errors"],
        serde_json::json!([]),
        "no console errors or warnings"
    );
    assert_eq!(report["webgl"], true, "a live WebGL context");

    let bvh = Bvh::from_file(&bvh_path).unwrap();
    assert_eq!(report["bones"].as_u64().unwrap() as usize, bones(&bvh));
    // BVHLoader keys frame i at i * frame_time, so the clip ends at the last frame's time.
    let want = (bvh.frames() - 1) as f64 * bvh.frame_time;
    let duration = report["duration"].as_f64().unwrap();
    assert!(
        (duration - want).abs() < 1e-5,
        "clip {duration} s, BVH {want} s"
    );
}

#[test]
fn screenshot_shows_the_skeleton() {
    let (dir, _bvh, page) = synth_and_view();
    let shot = dir.path().join("shot.png");
    let out = chromium(
        &page,
        &[
            &format!("--screenshot={}", shot.display()),
            "--virtual-time-budget=2000",
        ],
    );
    assert!(
        shot.exists(),
        "screenshot written: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3);
    // The background and the floor grid are grey; SkeletonHelper draws its bones in blue to
    // green, so coloured pixels are skeleton.
    let coloured = buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|p| {
            let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
            r.max(g).max(b) - r.min(g).min(b) > 80
        })
        .count();
    let total = (info.width * info.height) as usize;
    assert!(
        coloured >= 200 && coloured * 10 < total,
        "{coloured} coloured pixels of {total}: a skeleton, not nothing and not a flood"
    );
}

#[test]
fn page_embeds_the_motion_and_the_speech() {
    let (_dir, bvh_path, page) = synth_and_view();
    let html = std::fs::read_to_string(&page).unwrap();
    let bvh = Bvh::from_file(&bvh_path).unwrap();
    let text = bvh.to_bvh_string();
    let embedded = serde_json::to_string(&text).unwrap().replace("</", "<\\/");
    assert!(html.contains(&embedded), "the BVH text, JSON-quoted");

    let prefix = "data:audio/wav;base64,";
    let at = html.find(prefix).expect("the speech as a data URL") + prefix.len();
    let b64 = &html[at..at + html[at..].find('"').unwrap()];
    let wav = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let played = stylegestures::audio::parse_wav(&wav).unwrap();
    let given = stylegestures::audio::read_wav(&speech_wav()).unwrap();
    assert_eq!(played.sample_rate, given.sample_rate);
    assert_eq!(played.samples.len(), given.samples.len());
    // 16-bit PCM in the page: within half a step of the input.
    let worst = played
        .samples
        .iter()
        .zip(&given.samples)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst <= 0.5 / 32768.0 + 1e-7, "worst sample error {worst}");
    assert!(
        html.contains("MIT License"),
        "three.js's licence goes with its code"
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("p.html");
    let missing = exe()
        .arg("view")
        .arg(dir.path().join("none.bvh"))
        .arg("-o")
        .arg(&page)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        !missing.status.success() && err.contains("none.bvh"),
        "{err}"
    );

    let bvh = dir.path().join("g.bvh");
    run_ok(exe().arg("synth").arg(speech_wav()).arg("-o").arg(&bvh));
    let not_wav = dir.path().join("noise.wav");
    std::fs::write(&not_wav, b"not a wav file at all").unwrap();
    let bad = exe()
        .arg("view")
        .arg(&bvh)
        .arg("--audio")
        .arg(&not_wav)
        .arg("-o")
        .arg(&page)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("noise.wav"), "{err}");
    assert!(!page.exists(), "no page is left behind");
}
