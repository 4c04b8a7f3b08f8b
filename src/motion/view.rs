//! `stylegestures view`: one self-contained HTML page that plays a BVH in the browser,
//! offline, with its speech. The page is three.js (its BVHLoader and SkeletonHelper) and a
//! small player (`assets/viewer/entry.js`), bundled once by `assets/viewer/build.sh` and
//! embedded here; the BVH text and the audio (as 16-bit WAV, base64) go into the page.

use anyhow::{bail, Result};
use base64::Engine as _;

use super::bvh::Bvh;
use crate::audio::Audio;

/// three.js 0.187 core + BVHLoader + the player, minified (MIT: `assets/viewer/THREE-LICENSE`).
const VIEWER_BUNDLE: &str = include_str!("../../assets/viewer/three-bvh.min.js");
/// three.js's licence, kept in the page next to the code it covers.
const THREE_LICENSE: &str = include_str!("../../assets/viewer/THREE-LICENSE");

/// The page for `bvh` (and `audio`, which becomes the clock that drives the motion).
/// `title` is shown in the tab and above the player.
pub fn page(bvh: &Bvh, audio: Option<&Audio>, title: &str) -> Result<String> {
    if bvh.frames() == 0 {
        bail!("the motion has no frames");
    }
    let bvh_json = script_safe(&serde_json::to_string(&bvh.to_bvh_string())?);
    let audio_tag = match audio {
        Some(a) => format!(
            r#"<audio id="audio" preload="auto" src="data:audio/wav;base64,{}"></audio>"#,
            base64::engine::general_purpose::STANDARD.encode(crate::audio::encode_wav_i16(a)?)
        ),
        None => r#"<audio id="audio"></audio>"#.to_string(),
    };
    let title = html_escape(title);
    let licence = THREE_LICENSE.replace("*/", "* /");
    Ok(format!(
        r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="stylegestures {version}">
<title>{title}</title>
<style>
html, body {{ margin: 0; height: 100%; font: 14px system-ui, sans-serif; background: #f4f4f4; }}
body {{ display: flex; flex-direction: column; }}
header {{ padding: 6px 12px; color: #333; }}
#stage {{ flex: 1; min-height: 200px; }}
#controls {{ display: flex; gap: 10px; align-items: center; padding: 8px 12px; }}
#seek {{ flex: 1; }}
#time {{ font-variant-numeric: tabular-nums; min-width: 10em; text-align: right; }}
</style>
</head>
<body>
<header>{title}</header>
<div id="stage"></div>
<div id="controls">
<button id="play" type="button">Play</button>
<input id="seek" type="range" min="0" max="1" step="0.001" value="0" aria-label="time">
<span id="time"></span>
</div>
{audio_tag}
<pre id="report" hidden></pre>
<script>
/* three.js, https://threejs.org/, bundled with BVHLoader and the stylegestures player.
{licence}*/
{bundle}
</script>
<script>
StyleGesturesViewer.start({{ bvhText: {bvh_json}, hasAudio: {has_audio} }});
</script>
</body>
</html>
"#,
        version = env!("CARGO_PKG_VERSION"),
        bundle = script_safe(VIEWER_BUNDLE),
        has_audio = audio.is_some(),
    ))
}

/// Text that can sit inside a `<script>` element: no `</script` (nor `<!--`) can end it early.
fn script_safe(js: &str) -> String {
    js.replace("</", "<\\/").replace("<!--", "<\\!--")
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_text_cannot_close_its_element() {
        let s = script_safe(r#"a = "</script><!-- x";"#);
        assert!(!s.to_ascii_lowercase().contains("</script"));
        assert!(!s.contains("<!--"));
    }

    #[test]
    fn the_bundle_needs_no_escaping() {
        // script_safe rewrites `</` inside string literals only harmlessly; the bundle has none.
        assert!(
            !VIEWER_BUNDLE.contains("</"),
            "the bundle holds `</`: check script_safe still fits"
        );
        assert!(VIEWER_BUNDLE.contains("StyleGesturesViewer"));
    }
}
