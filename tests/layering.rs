//! The host crate's topics use each other only downwards (the rule in src/lib.rs): a
//! `crate::TOPIC` path in a topic's files must name an allowed topic.

use std::path::Path;

const ALLOWED: &[(&str, &[&str])] = &[
    ("io", &[]),
    ("audio", &["io"]),
    ("cli", &[]),
    ("motion", &["io", "audio"]),
    ("flow", &["io", "audio", "motion"]),
    ("import", &["io", "audio", "motion", "flow"]),
];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn topics_use_each_other_only_downwards() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let topics: Vec<&str> = ALLOWED.iter().map(|(t, _)| *t).collect();
    let mut checked = 0;
    for (topic, allowed) in ALLOWED {
        let mut files = Vec::new();
        rust_files(&src.join(topic), &mut files);
        assert!(!files.is_empty(), "src/{topic} has Rust files");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (i, _) in text.match_indices("crate::") {
                let rest = &text[i + "crate::".len()..];
                let used: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if topics.contains(&used.as_str()) && used != *topic {
                    assert!(
                        allowed.contains(&used.as_str()),
                        "{} uses crate::{used}; {topic} may use only {allowed:?}",
                        f.display()
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(
        checked > 10,
        "the check saw the crate's cross-topic uses ({checked})"
    );
}
