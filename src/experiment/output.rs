//! The output directory of a run (`--out` of `stlc mpc` and `stlc sweep`).
//!
//! Two promises: a run that fails before it has results leaves no directory behind (the
//! caller opens the directory only once it has something to write), and a reused directory
//! holds no file of an earlier run that this run did not write again. Without the second, a
//! run without `--compare-linear` in the directory of one with it leaves the old `_linear`
//! trace and figures beside the new ones, and a reader takes them for this run's.
//!
//! The files a run wrote are listed in [`MANIFEST`] in the directory. The next run into it
//! removes the listed files it does not write again; files it never listed (the user's own)
//! are left alone.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::ExperimentError;

/// Name of the list of files the last run wrote, one per line, in the output directory.
pub const MANIFEST: &str = ".stlc-outputs";

/// An output directory being written (see the module documentation).
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    written: BTreeSet<String>,
}

impl OutputDir {
    /// Creates `dir` (and its parents) if missing.
    ///
    /// Errors: [`ExperimentError::Io`] when it cannot be created.
    pub fn create(dir: &Path) -> Result<Self, ExperimentError> {
        std::fs::create_dir_all(dir).map_err(|source| ExperimentError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            written: BTreeSet::new(),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The path of output file `name` in the directory, recorded as written by this run.
    pub fn file(&mut self, name: &str) -> PathBuf {
        self.written.insert(name.to_owned());
        self.dir.join(name)
    }

    /// Records files written into the directory by someone else (the figure writers) as
    /// this run's; paths outside the directory are ignored.
    pub fn record<'a>(&mut self, paths: impl IntoIterator<Item = &'a PathBuf>) {
        for path in paths {
            if path.parent() == Some(self.dir.as_path())
                && let Some(name) = path.file_name().and_then(|n| n.to_str())
            {
                self.written.insert(name.to_owned());
            }
        }
    }

    /// Removes the files the previous run listed and this run did not write, and lists this
    /// run's files for the next. Returns the names removed.
    ///
    /// Only plain file names of the list are removed, never a path with a separator or a
    /// directory, so that an edited list cannot reach outside the directory.
    ///
    /// Errors: [`ExperimentError::Io`] when a stale file or the list cannot be written or
    /// removed.
    pub fn finish(self) -> Result<Vec<String>, ExperimentError> {
        let manifest = self.dir.join(MANIFEST);
        let io = |path: &Path, source| ExperimentError::Io {
            path: path.display().to_string(),
            source,
        };
        let previous = match std::fs::read_to_string(&manifest) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(io(&manifest, e)),
        };
        let mut removed = Vec::new();
        for name in previous.lines().map(str::trim) {
            let plain = !name.is_empty()
                && name != MANIFEST
                && Path::new(name).file_name() == Some(std::ffi::OsStr::new(name));
            if !plain || self.written.contains(name) {
                continue;
            }
            let stale = self.dir.join(name);
            match std::fs::symlink_metadata(&stale) {
                Ok(meta) if meta.is_file() => {
                    std::fs::remove_file(&stale).map_err(|e| io(&stale, e))?;
                    removed.push(name.to_owned());
                }
                _ => {}
            }
        }
        let list: String = self.written.iter().map(|n| format!("{n}\n")).collect();
        std::fs::write(&manifest, list).map_err(|e| io(&manifest, e))?;
        Ok(removed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_run_removes_only_its_own_stale_files() {
        let dir = std::env::temp_dir().join(format!("stlc-output-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut first = OutputDir::create(&dir).unwrap_or_else(|e| panic!("{e}"));
        for name in ["trace.csv", "trace_linear.csv"] {
            std::fs::write(first.file(name), "x").unwrap_or_else(|e| panic!("{e}"));
        }
        assert!(first.finish().unwrap_or_else(|e| panic!("{e}")).is_empty());
        std::fs::write(dir.join("notes.txt"), "mine").unwrap_or_else(|e| panic!("{e}"));

        let mut second = OutputDir::create(&dir).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(second.file("trace.csv"), "y").unwrap_or_else(|e| panic!("{e}"));
        let removed = second.finish().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(removed, ["trace_linear.csv"]);
        assert!(!dir.join("trace_linear.csv").exists());
        assert!(dir.join("trace.csv").exists());
        assert!(dir.join("notes.txt").exists());

        // A list edited to point elsewhere removes nothing outside the directory.
        let outside = dir.with_extension("keep");
        std::fs::write(&outside, "keep").unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(dir.join(MANIFEST), format!("{}\n../x\n", outside.display()))
            .unwrap_or_else(|e| panic!("{e}"));
        let third = OutputDir::create(&dir).unwrap_or_else(|e| panic!("{e}"));
        assert!(third.finish().unwrap_or_else(|e| panic!("{e}")).is_empty());
        assert!(outside.exists());
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_file(&outside);
    }
}
