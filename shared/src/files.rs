//! Writing the user's output files safely: the one writer of every output
//! that replaces a whole file (stats, policies, a study's results, a
//! solver's policy). Reads are capped by [`crate::limits::read_capped`].
//!
//! The rules: the bytes go to a temporary file beside the target, are
//! synced, then renamed over it, so a reader (or the next run) sees the old
//! file or the new one, never half of one, and a failed write (a full disk)
//! leaves nothing under the final name. A target that exists and is not a
//! regular file (a FIFO, a device, a directory) is refused, never replaced;
//! a symbolic link is followed, and the file it names is replaced.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` by the rules above. The error names the file
/// and the OS's reason (e.g. "No space left on device").
pub fn write_replacing(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_whole(path, bytes, true)
}

/// [`write_replacing`] without the sync: still whole or not at all for a
/// reader, not durable across a crash of the machine. For a file rewritten
/// every second from a run's event loop (`--stats`), where a sync could
/// stall a step.
pub fn write_replacing_unsynced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_whole(path, bytes, false)
}

/// [`write_replacing`] that `abort` can stop from another thread (Ctrl-C
/// during a large policy's write): the bytes go out in chunks of
/// [`ABORT_CHUNK`], and an abort between two of them, or before the
/// rename, removes the temporary file at once; the target keeps its old
/// contents (or stays absent). An aborted write is an
/// [`std::io::ErrorKind::Interrupted`] error.
pub fn write_replacing_unless(path: &Path, bytes: &[u8], abort: &Abort) -> std::io::Result<()> {
    write_chunks(path, bytes, true, Some(abort))
}

/// The most bytes [`write_replacing_unless`] writes between two looks at
/// its [`Abort`].
pub const ABORT_CHUNK: usize = 8 << 20;

/// Stops a [`write_replacing_unless`] of another thread.
#[derive(Debug, Default)]
pub struct Abort {
    /// Whether aborted, and the temporary file being written, if any. The
    /// writer creates and renames it only while holding the lock, so an
    /// abort either finds it (and removes it) or comes after the rename.
    state: std::sync::Mutex<(bool, Option<PathBuf>)>,
    aborted: std::sync::atomic::AtomicBool,
}

impl Abort {
    /// Stops the write: its temporary file is removed now, and the writer
    /// gives up at its next look.
    pub fn abort(&self) {
        self.aborted
            .store(true, std::sync::atomic::Ordering::SeqCst);
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        state.0 = true;
        if let Some(tmp) = state.1.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }

    fn aborted(&self) -> bool {
        self.aborted.load(std::sync::atomic::Ordering::SeqCst)
    }
}

fn interrupted() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::Interrupted,
        "interrupted: nothing was written",
    )
}

fn write_whole(path: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    write_chunks(path, bytes, sync, None)
}

fn write_chunks(
    path: &Path,
    bytes: &[u8],
    sync: bool,
    abort: Option<&Abort>,
) -> std::io::Result<()> {
    let target = target_of(path)?;
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = target.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    // Holds `abort`'s lock while the temporary file is created or renamed.
    let locked = |step: &mut dyn FnMut() -> std::io::Result<()>, created: Option<bool>| {
        let Some(abort) = abort else {
            return step();
        };
        let mut state = abort.state.lock().unwrap_or_else(|e| e.into_inner());
        if state.0 {
            return Err(interrupted());
        }
        step()?;
        state.1 = match created {
            Some(true) => Some(tmp.clone()),
            _ => None,
        };
        Ok(())
    };
    let mut file = None;
    let written = (|| {
        locked(
            &mut || {
                file = Some(
                    std::fs::OpenOptions::new()
                        .write(true)
                        .create_new(true)
                        .open(&tmp)?,
                );
                Ok(())
            },
            Some(true),
        )?;
        let Some(file) = file.as_mut() else {
            return Err(interrupted());
        };
        let chunk = if abort.is_some() {
            ABORT_CHUNK
        } else {
            bytes.len().max(1)
        };
        for piece in bytes.chunks(chunk) {
            if abort.is_some_and(Abort::aborted) {
                return Err(interrupted());
            }
            file.write_all(piece)?;
        }
        if sync {
            file.sync_all()?;
        }
        locked(&mut || std::fs::rename(&tmp, &target), Some(false))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.map_err(|e| named(path, e))
}

/// Whether [`write_replacing`] may write `path` (it is a regular file, a
/// link to one, or nothing yet): for an output written late, to refuse it
/// before the work.
pub fn check_output(path: &Path) -> std::io::Result<()> {
    target_of(path).map(drop)
}

/// The file to replace: `path`, or the file its symbolic links name; an
/// error if that exists and is not a regular file.
fn target_of(path: &Path) -> std::io::Result<PathBuf> {
    let meta = match std::fs::metadata(path) {
        Ok(meta) => meta,
        // A new file (or a dangling link, written as a new file at the link).
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(path.to_path_buf()),
        Err(e) => return Err(named(path, e)),
    };
    let Some(what) = not_a_regular_file(&meta.file_type()) else {
        return match std::fs::symlink_metadata(path) {
            Ok(link) if link.file_type().is_symlink() => std::fs::canonicalize(path),
            _ => Ok(path.to_path_buf()),
        };
    };
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!(
            "{} is {what}, which an output never replaces: give the path of a regular file, or of a new one",
            path.display()
        ),
    ))
}

/// What a file of type `kind` is, if it is not a regular file ("a FIFO
/// (named pipe)", "a character device", ...): for the refusals of
/// [`write_replacing`] and [`crate::limits::read_capped`].
pub fn not_a_regular_file(kind: &std::fs::FileType) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    Some(if kind.is_file() {
        return None;
    } else if kind.is_dir() {
        "a directory"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    })
}

/// `error` with the file's path in front, unless it already names it.
fn named(path: &Path, error: std::io::Error) -> std::io::Error {
    if error.kind() == std::io::ErrorKind::InvalidInput {
        return error;
    }
    std::io::Error::new(error.kind(), format!("writing {}: {error}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ap-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("a scratch folder");
        dir
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .expect("reading the scratch folder")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn a_file_is_written_and_replaced_whole() {
        let dir = scratch("replace");
        let path = dir.join("out.json");
        write_replacing(&path, b"first").expect("a new file");
        write_replacing(&path, b"second").expect("replaced");
        assert_eq!(std::fs::read(&path).expect("read back"), b"second");
        assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_link_is_followed_and_stays_a_link() {
        let dir = scratch("link");
        let real = dir.join("real.csv");
        std::fs::write(&real, "old").expect("the real file");
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink(&real, &link).expect("a link");
        write_replacing(&link, b"new").expect("through the link");
        assert!(
            std::fs::symlink_metadata(&link)
                .expect("the link")
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&real).expect("read back"), b"new");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_fifo_a_device_and_a_directory_are_never_replaced() {
        let dir = scratch("special");
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        let mut cases = vec![
            (PathBuf::from("/dev/null"), "a character device"),
            (dir.clone(), "a directory"),
        ];
        if made.is_ok_and(|s| s.success()) {
            cases.push((fifo.clone(), "a FIFO"));
        } else {
            eprintln!("skipped the FIFO case: mkfifo is not available here");
        }
        for (path, what) in cases {
            let err = write_replacing(&path, b"x").expect_err("refused");
            assert!(err.to_string().contains(what), "{}: {err}", path.display());
        }
        if fifo.exists() {
            let kind = std::fs::symlink_metadata(&fifo)
                .expect("the FIFO")
                .file_type();
            assert!(
                std::os::unix::fs::FileTypeExt::is_fifo(&kind),
                "still a FIFO"
            );
        }
        assert!(leftovers(&dir).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_leaves_nothing_under_the_final_name() {
        let dir = scratch("fail");
        // A folder that does not exist: the temporary file cannot be made.
        let path = dir.join("missing").join("policy.postcard");
        let err = write_replacing(&path, b"x").expect_err("no folder");
        assert!(err.to_string().contains("policy.postcard"), "{err}");
        assert!(!path.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_aborted_write_leaves_the_old_file_and_no_temporary_file() {
        let dir = scratch("abort");
        let path = dir.join("policy.postcard");
        std::fs::write(&path, b"old").expect("an old file");
        let abort = Abort::default();
        abort.abort();
        let err = write_replacing_unless(&path, b"new", &abort).expect_err("aborted");
        assert_eq!(err.kind(), std::io::ErrorKind::Interrupted);
        assert_eq!(std::fs::read(&path).expect("the old file"), b"old");
        assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
        // Aborted from another thread while it writes (or before it starts)
        // 64 chunks: the file is the old one or the new one, whole, and no
        // temporary file stays.
        let big = vec![7u8; 64 * ABORT_CHUNK];
        let abort = std::sync::Arc::new(Abort::default());
        let writer = {
            let (abort, path, big) = (abort.clone(), path.clone(), big.clone());
            std::thread::spawn(move || write_replacing_unless(&path, &big, &abort))
        };
        abort.abort();
        let result = writer.join().expect("the writer");
        let now = std::fs::read(&path).expect("the file");
        match result {
            Ok(()) => assert_eq!(now.len(), big.len()),
            Err(e) => {
                assert_eq!(e.kind(), std::io::ErrorKind::Interrupted, "{e}");
                assert_eq!(now, b"old");
            }
        }
        assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
        // Without an abort it is write_replacing.
        write_replacing_unless(&path, b"new", &Abort::default()).expect("written");
        assert_eq!(std::fs::read(&path).expect("the file"), b"new");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
