//! The tables of docs/bad-input.md and the README: rows of (input, fault, message) rendered as markdown and
//! checked against (or, with `STYLEGESTURES_BLESS=1`, written into) a marked section.

use std::path::{Path, PathBuf};

/// The workspace root (the training crate's tests run from `train/`).
fn root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    if here.join("tests/fixtures").is_dir() {
        here.to_path_buf()
    } else {
        here.join("..")
    }
}

/// A message with this machine's paths replaced: the case folder by `DIR`, the repository by
/// `.`.
pub fn normalise(message: &str, dir: &Path) -> String {
    let repo = root().canonicalize().unwrap();
    message
        .replace(&*dir.display().to_string(), "DIR")
        .replace(&*repo.display().to_string(), ".")
        .replace(&*root().display().to_string(), ".")
        .trim_end()
        .to_string()
}

pub fn table(rows: &[(String, String, String)]) -> String {
    let mut t = String::from(
        "| input | fault | what the user sees (stderr, exit code 1) |\n|---|---|---|\n",
    );
    for (input, fault, message) in rows {
        t.push_str(&format!(
            "| {input} | {fault} | `{}` |\n",
            message.replace('|', "\\|").replace('`', "'")
        ));
    }
    t
}

/// The files that carry the tables, each between the same markers: the README (folded) and
/// docs/bad-input.md (with the explanations).
const DOCS: [&str; 2] = ["README.md", "docs/bad-input.md"];

/// Checks (or with STYLEGESTURES_BLESS=1 rewrites) the section `name` of every file in
/// [`DOCS`].
pub fn check_doc_section(name: &str, body: &str) {
    for doc in DOCS {
        check_section_of(doc, name, body);
    }
}

fn check_section_of(file: &str, name: &str, body: &str) {
    let path = root().join(file);
    let doc = std::fs::read_to_string(&path).unwrap();
    let (open, close) = (
        format!("<!-- table:{name} -->\n"),
        format!("<!-- /table:{name} -->"),
    );
    let start = doc
        .find(&open)
        .unwrap_or_else(|| panic!("{file}: no {open:?} marker"))
        + open.len();
    let end = doc
        .find(&close)
        .unwrap_or_else(|| panic!("{file}: no {close:?} marker"));
    if std::env::var_os("STYLEGESTURES_BLESS").is_some() {
        let new = format!("{}{body}{}", &doc[..start], &doc[end..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    let current = &doc[start..end];
    if current != body {
        let mut diff = String::new();
        for line in body.lines() {
            if !current.contains(line) {
                diff.push_str(&format!("now:      {line}\n"));
            }
        }
        for line in current.lines() {
            if !body.contains(line) {
                diff.push_str(&format!("the table: {line}\n"));
            }
        }
        panic!(
            "{file} ({name}) no longer shows what the commands print; rerun with \
             STYLEGESTURES_BLESS=1 if the change is meant:\n{diff}"
        );
    }
}
