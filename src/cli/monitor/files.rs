//! The files of `stlc monitor`: a trace opened only when it is a regular file, and a
//! `--full` output refused when it is an input.

use std::path::Path;

use super::{FullOverwritesInput, Io, NotRegularFile};
use crate::cli::CliError;

/// Opens a trace file, refusing anything but a regular file: a device such as `/dev/zero`
/// never ends, and opening a FIFO blocks until a writer comes.
pub(super) fn open_trace(path: &Path) -> Result<std::fs::File, CliError> {
    let io = |source| {
        CliError::usage(Io {
            path: path.display().to_string(),
            action: "read",
            source,
        })
    };
    // `metadata` follows symbolic links and, unlike `open`, does not block on a FIFO.
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(CliError::usage(NotRegularFile {
            path: path.display().to_string(),
            kind: file_kind(&meta.file_type()),
        }));
    }
    std::fs::File::open(path).map_err(io)
}

fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a file"
    }
}

/// Fails when the `--full` output is the same file as `input` (by path after resolving
/// links, or by device and inode for hard links).
pub(super) fn refuse_overwrite(
    full: &Path,
    input: &Path,
    role: &'static str,
) -> Result<(), CliError> {
    let same = match (std::fs::metadata(full), std::fs::metadata(input)) {
        (Ok(a), Ok(b)) => same_file(&a, &b) || canonical_eq(full, input),
        // A `--full` file that does not exist yet cannot be an existing input.
        _ => false,
    };
    if same {
        return Err(CliError::usage(FullOverwritesInput {
            full: full.display().to_string(),
            input: input.display().to_string(),
            role,
        }));
    }
    Ok(())
}

fn canonical_eq(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}
