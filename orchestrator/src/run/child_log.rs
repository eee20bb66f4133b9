//! The children's output when it goes to a log file (an experiment's block):
//! every child writes its stdout and stderr into one pipe, and a thread
//! copies the pipe into the file. If the file cannot be written (a full
//! disk, a quota), the thread says so once on the orchestrator's stderr and
//! copies the rest there, so that a child's error still reaches the user's
//! terminal rather than vanishing into a log that is empty.

use std::io::{PipeWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use anyhow::Context;

/// How long [`ChildLog::close`] waits for the copy to end once every child
/// is gone (a writer still open elsewhere would otherwise hold it).
const CLOSE_WAIT: Duration = Duration::from_secs(2);

/// The pipe the children write to and the thread that copies it.
pub(super) struct ChildLog {
    path: PathBuf,
    writer: Option<PipeWriter>,
    /// Why the file could not be written, once the copy has ended.
    done: mpsc::Receiver<Option<String>>,
}

impl ChildLog {
    /// Appends to `path` (created if missing) through a new pipe.
    pub(super) fn open(path: &Path) -> anyhow::Result<ChildLog> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening the log file {}", path.display()))?;
        let (reader, writer) = std::io::pipe().context("creating the children's log pipe")?;
        let (tx, done) = mpsc::channel();
        let shown = path.to_path_buf();
        std::thread::Builder::new()
            .name("child-log".into())
            .spawn(move || {
                let _ = tx.send(copy(reader, file, &shown, &mut std::io::stderr()));
            })
            .context("starting the children's log thread")?;
        Ok(ChildLog {
            path: path.to_path_buf(),
            writer: Some(writer),
            done,
        })
    }

    /// A writer for one child's stdout or stderr.
    pub(super) fn writer(&self) -> anyhow::Result<PipeWriter> {
        self.writer
            .as_ref()
            .context("the children's log is closed")?
            .try_clone()
            .with_context(|| format!("sharing the log file {}", self.path.display()))
    }

    /// Ends the copy once the children are gone: why the file could not be
    /// written, if it could not.
    pub(super) fn close(&mut self) -> Option<String> {
        self.writer = None;
        self.done.recv_timeout(CLOSE_WAIT).ok().flatten()
    }
}

/// Copies `reader` into `file` until every writer is closed; after the
/// first failed write, says why on `fallback` and copies there instead.
/// Why the file failed, if it did.
fn copy(
    mut reader: impl Read,
    mut file: impl Write,
    path: &Path,
    fallback: &mut impl Write,
) -> Option<String> {
    let mut failure: Option<String> = None;
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = match reader.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => break,
        };
        let chunk = &buf[..n];
        if failure.is_none()
            && let Err(e) = file.write_all(chunk).and_then(|()| file.flush())
        {
            let why = format!("{}: {e}", path.display());
            // One write for the line, as the logger does.
            let _ = fallback.write_all(
                format!(
                    "orchestrator: warning: the log file {why}; the run's own processes write here instead\n"
                )
                .as_bytes(),
            );
            failure = Some(why);
        }
        if failure.is_some() {
            let _ = fallback.write_all(chunk);
        }
    }
    failure
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file that takes `room` bytes, then fails as a full disk does.
    struct Full {
        room: usize,
        taken: Vec<u8>,
    }

    impl Write for Full {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.room == 0 {
                return Err(std::io::Error::from(std::io::ErrorKind::StorageFull));
            }
            let n = buf.len().min(self.room);
            self.room -= n;
            self.taken.extend_from_slice(&buf[..n]);
            Ok(n)
        }

        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn everything_reaches_the_file_while_it_has_room() {
        let mut file = Full {
            room: 1 << 20,
            taken: Vec::new(),
        };
        let mut terminal = Vec::new();
        let text = b"robot: planned\nuav-swarm[3]: joined\n";
        let failure = copy(&text[..], &mut file, Path::new("a.log"), &mut terminal);
        assert_eq!(failure, None);
        assert_eq!(file.taken, text);
        assert!(terminal.is_empty());
    }

    #[test]
    fn a_full_file_sends_the_rest_to_the_terminal_with_the_reason() {
        let mut file = Full {
            room: 0,
            taken: Vec::new(),
        };
        let mut terminal = Vec::new();
        let text = b"robot: error: the run's budget cannot be used\n";
        let failure = copy(
            &text[..],
            &mut file,
            Path::new("out/greedy.log"),
            &mut terminal,
        )
        .expect("the failure");
        assert!(failure.starts_with("out/greedy.log: "), "{failure}");
        let shown = String::from_utf8(terminal).expect("text");
        let mut lines = shown.lines();
        let warning = lines.next().expect("the warning");
        assert!(
            warning.starts_with("orchestrator: warning: the log file out/greedy.log: ")
                && warning.ends_with("; the run's own processes write here instead"),
            "{warning}"
        );
        assert_eq!(
            lines.next(),
            Some("robot: error: the run's budget cannot be used")
        );
    }

    #[test]
    fn the_pipe_is_copied_until_every_writer_is_closed() {
        let dir = std::env::temp_dir().join(format!("child-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let path = dir.join("block.log");
        let mut log = ChildLog::open(&path).expect("opened");
        let mut a = log.writer().expect("a writer");
        let mut b = log.writer().expect("a writer");
        a.write_all(b"one\n").expect("written");
        drop(a);
        b.write_all(b"two\n").expect("written");
        drop(b);
        assert_eq!(log.close(), None);
        assert_eq!(
            std::fs::read_to_string(&path).expect("the log"),
            "one\ntwo\n"
        );
        assert!(log.writer().is_err(), "closed");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
