//! File helpers: output that never leaves a half-written file behind, and the name lists of
//! data folders (`heldout.txt`).

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The temporary file next to `path` that an atomic write of `path` goes through
/// (`.NAME.PID.tmp`): for writers that cannot use [`write_atomic`] (another program writes
/// it), to rename over `path` when complete.
pub fn temporary_path(path: &Path) -> std::path::PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    folder_of(path).join(format!(".{name}.{}.tmp", std::process::id()))
}

/// Writes `bytes` to a temporary file next to `path`, syncs it, then renames it over `path`.
/// On any failure the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = folder_of(path);
    let tmp = temporary_path(path);
    let result = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // The rename itself reaches the disk with the folder's entry; where a folder cannot be
        // opened as a file (not on Unix) the rename is still atomic, only not yet durable.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("{}: cannot write", path.display()))
}

/// Makes a write beyond the file-size limit (`ulimit -f`) an error instead of a kill: by
/// default SIGXFSZ ends the process before it can say why or clean up its temporary file. With
/// the signal caught, the write fails with EFBIG ("File too large"), which [`write_atomic`]
/// reports with the file's name. Call once at the start of a binary; a no-op off Unix.
pub fn report_file_size_limit() {
    #[cfg(unix)]
    {
        let seen = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        // Registration fails only for signals that cannot be caught; SIGXFSZ can be.
        let _ = signal_hook::flag::register(signal_hook::consts::SIGXFSZ, seen);
    }
}

/// Removes the temporary files that [`write_atomic`] leaves in `dir` when its process is
/// killed mid-write (`.NAME.PID.tmp`). Only for folders that one process owns, such as a
/// training run's. Returns how many were removed.
pub fn remove_stale_temporaries(dir: &Path) -> Result<usize> {
    let mut removed = 0;
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e).with_context(|| format!("{}: cannot list", dir.display())),
    };
    for entry in entries {
        let entry = entry.with_context(|| format!("{}: cannot list", dir.display()))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(".tmp") && entry.path().is_file() {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("{}: cannot remove", entry.path().display()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// A list of names, one per line (surrounding blanks trimmed; blank lines and lines starting
/// with `#` ignored), as in a data folder's `heldout.txt`.
pub fn read_name_list(path: &Path) -> Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_string)
        .collect())
}
