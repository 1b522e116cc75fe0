//! Where the tool's output goes: files written atomically (nothing half-written on failure)
//! and the progress bar on stderr. Utilities: no import from the crate.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The tool's progress bar on stderr: `{elapsed} [bar] {pos}/{len}` followed by `tail` (an
/// indicatif template, e.g. `"runs ({eta} left) {msg}"`); hidden unless `show`.
pub fn progress_bar(show: bool, len: u64, tail: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    let template = format!("{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {tail}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// A file that could not be written, with its path.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: std::io::Error,
}

/// [`write_atomic`], the error naming the file.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic(path, bytes).map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })
}

/// Makes sure `dir` is a folder the tool can write in, before any computation: creates it (and
/// its parents) if missing, and writes and removes a probe file there. A path that exists as a
/// file is an error saying so.
pub fn prepare_dir(dir: &Path) -> Result<(), WriteError> {
    let fail = |source| WriteError {
        path: dir.to_path_buf(),
        source,
    };
    if dir.exists() && !dir.is_dir() {
        return Err(fail(std::io::Error::other(
            "exists and is not a folder (--out names a folder)",
        )));
    }
    std::fs::create_dir_all(dir).map_err(fail)?;
    let probe = dir.join(format!(".drcc-write-test.{}", std::process::id()));
    std::fs::File::create(&probe).map_err(fail)?;
    std::fs::remove_file(&probe).map_err(fail)
}
