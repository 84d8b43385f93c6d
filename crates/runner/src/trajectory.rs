//! `trajectory.csv`: one row per control sample, `t` then a column per joint and signal
//! (`q.<joint>`, `qd.<joint>`, ...; see [`tddob_lab::signals`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::Duration;

use tddob_lab::signals::csv_signals;

use crate::error::Error;
use crate::experiment::{Row, RowSink};

/// The header of a trajectory of `joints`: `t`, then each joint's signals.
pub fn header(joints: &[String]) -> Vec<String> {
    std::iter::once("t".to_string())
        .chain(
            joints
                .iter()
                .flat_map(|j| csv_signals().map(move |c| format!("{}.{j}", c.name))),
        )
        .collect()
}

/// Rows handed to the writer thread at a time.
const BLOCK: usize = 1000;

/// Longest wait for the writer to finish its last blocks at the end of a run (a healthy disk
/// needs milliseconds); a signal during the wait cuts it to [`crate::signal::GRACE`].
pub const FINISH_TIMEOUT: Duration = Duration::from_secs(60);

/// Streams rows to a CSV file. Numbers are written in their shortest round-trip form (ryu),
/// so equal files mean bit-identical runs. The header goes through the csv crate (a joint name
/// may need quoting); the rows are numbers only. Formatting and writing happen on a writer
/// thread, in blocks of `BLOCK` rows, so they overlap the simulation on a second core.
///
/// A disk that stops taking writes never holds the run for ever: a signal while the sink
/// waits for the writer ends the wait after [`crate::signal::GRACE`], and the end of the run
/// waits at most [`FINISH_TIMEOUT`]; either is an error naming the file.
pub struct CsvSink {
    path: PathBuf,
    /// Numbers per row: `t` and the joint columns.
    width: usize,
    /// The block being filled, row-major.
    block: Vec<f64>,
    sender: Option<SyncSender<Vec<f64>>>,
    /// The writer's result, sent when it ends.
    done: Option<Receiver<std::io::Result<()>>>,
    /// The writer stopped answering: nothing more is sent, the error is the stall.
    stalled: bool,
}

/// The writer thread: formats every row of every block it receives, then flushes.
fn write_rows(
    mut out: BufWriter<File>,
    blocks: std::sync::mpsc::Receiver<Vec<f64>>,
    width: usize,
) -> std::io::Result<()> {
    let mut number = ryu::Buffer::new();
    let mut line: Vec<u8> = Vec::with_capacity(32 * width);
    for block in blocks {
        for row in block.chunks_exact(width) {
            line.clear();
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    line.push(b',');
                }
                line.extend_from_slice(number.format(*v).as_bytes());
            }
            line.push(b'\n');
            out.write_all(&line)?;
        }
    }
    out.flush()
}

impl CsvSink {
    pub fn create(path: &Path, joints: &[String]) -> Result<Self, Error> {
        let file =
            File::create(path).map_err(|e| Error::output_io(path, Some("cannot create"), e))?;
        let mut writer = BufWriter::with_capacity(1 << 16, file);
        let header = header(joints);
        {
            let mut csv = csv::Writer::from_writer(&mut writer);
            csv.write_record(&header)
                .map_err(|e| Error::output_io(path, None, e.into()))?;
            csv.flush().map_err(|e| Error::output_io(path, None, e))?;
        }
        let width = header.len();
        // Two blocks in flight at most: the simulation waits rather than buffering without end.
        let (sender, blocks) = sync_channel(2);
        let (report, done) = sync_channel(1);
        // Detached: a writer blocked in a stalled disk's write must not hold the process.
        std::thread::Builder::new()
            .name("csv-writer".into())
            .spawn(move || {
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    write_rows(writer, blocks, width)
                }))
                .unwrap_or_else(|_| Err(std::io::Error::other("the writer thread panicked")));
                let _ = report.send(result);
            })
            .map_err(|e| Error::output_io(path, Some("cannot start the writer"), e))?;
        Ok(CsvSink {
            path: path.to_path_buf(),
            width,
            block: Vec::with_capacity(BLOCK * width),
            sender: Some(sender),
            done: Some(done),
            stalled: false,
        })
    }

    /// The error of a writer that stopped taking rows.
    fn stall(&mut self) -> Error {
        self.stalled = true;
        self.sender = None;
        self.done = None;
        Error::output_io(
            &self.path,
            None,
            std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "the disk stopped taking writes (full or hung?); the file is incomplete",
            ),
        )
    }

    /// Hands the filled block to the writer; an error if the writer has stopped.
    fn send_block(&mut self) -> Result<(), Error> {
        if self.stalled {
            return Err(self.stall());
        }
        let block = std::mem::replace(&mut self.block, Vec::with_capacity(BLOCK * self.width));
        let Some(sender) = self.sender.clone() else {
            return Ok(());
        };
        let mut pending = Some(block);
        let sent = crate::signal::wait(Duration::MAX, |step| {
            match sender.try_send(pending.take().expect("a block to send")) {
                Ok(()) => Some(Ok(())),
                Err(TrySendError::Disconnected(_)) => Some(Err(())),
                Err(TrySendError::Full(back)) => {
                    pending = Some(back);
                    std::thread::sleep(step / 10);
                    None
                }
            }
        });
        match sent {
            Some(Ok(())) => Ok(()),
            // The writer only stops early on an I/O error: report it.
            Some(Err(())) => self.join().and(Err(Error::output_io(
                &self.path,
                None,
                std::io::Error::other("the writer stopped"),
            ))),
            None => Err(self.stall()),
        }
    }

    /// Closes the channel and waits (bounded) for the writer; its I/O error, if any.
    fn join(&mut self) -> Result<(), Error> {
        self.sender = None;
        let Some(done) = self.done.take() else {
            return Ok(());
        };
        let result = crate::signal::wait(FINISH_TIMEOUT, |step| match done.recv_timeout(step) {
            Ok(result) => Some(result),
            Err(RecvTimeoutError::Disconnected) => {
                Some(Err(std::io::Error::other("the writer thread ended")))
            }
            Err(RecvTimeoutError::Timeout) => None,
        });
        match result {
            Some(Ok(())) => Ok(()),
            Some(Err(e)) => Err(Error::output_io(&self.path, None, e)),
            None => Err(self.stall()),
        }
    }

    /// Writes and flushes everything recorded so far.
    pub fn finish(mut self) -> Result<(), Error> {
        self.send_block()?;
        self.join()
    }
}

impl Drop for CsvSink {
    /// A sink dropped without `finish` (an early return) still writes what it was given.
    fn drop(&mut self) {
        if self.done.is_some() && !self.stalled {
            let _ = self.send_block();
            let _ = self.join();
        }
    }
}

impl RowSink<Error> for CsvSink {
    fn record(&mut self, row: &Row) -> Result<(), Error> {
        self.block.push(row.time);
        for r in &row.joints {
            self.block.extend(csv_signals().map(|s| (s.value)(r)));
        }
        if self.block.len() >= BLOCK * self.width {
            self.send_block()?;
        }
        Ok(())
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_at_the_start_is_an_error_naming_the_file() {
        // /dev/full accepts the open and fails every write with ENOSPC: the header's flush.
        let error = CsvSink::create(Path::new("/dev/full"), &["j".to_string()])
            .err()
            .expect("an error");
        assert!(error.to_string().contains("/dev/full"), "{error}");
    }

    #[test]
    fn a_write_failing_in_the_writer_thread_is_reported_by_record_or_finish() {
        // A FIFO whose reader leaves after the header: the rows' writes fail with EPIPE on the
        // writer thread, and the sink reports it, naming the file.
        let dir = std::env::temp_dir().join(format!("tddob-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("trajectory.csv");
        let _ = std::fs::remove_file(&fifo);
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                let mut f = File::open(&fifo).unwrap();
                let mut header = [0u8; 16];
                std::io::Read::read(&mut f, &mut header).unwrap();
            })
        };
        let mut sink = CsvSink::create(&fifo, &["j".to_string()]).expect("opens");
        reader.join().unwrap();
        let recorded = (0..100 * BLOCK).try_for_each(|k| {
            sink.record(&Row {
                time: k as f64,
                joints: vec![crate::experiment::JointRow::default()],
                ..Row::default()
            })
        });
        let error = match recorded {
            Err(e) => e,
            Ok(()) => sink.finish().expect_err("the writes fail"),
        };
        assert!(error.to_string().contains("trajectory.csv"), "{error}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_disk_that_stops_taking_writes_ends_the_run_after_a_signal() {
        // A FIFO whose reader never reads: once the pipe is full every write blocks, as on a
        // hung disk. A signal then ends the wait (GRACE later) with an error naming the file.
        let dir = std::env::temp_dir().join(format!("tddob-stall-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("trajectory.csv");
        let _ = std::fs::remove_file(&fifo);
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || File::open(&fifo).unwrap())
        };
        let mut sink = CsvSink::create(&fifo, &["j".to_string()]).expect("opens");
        let _held = reader.join().unwrap();
        std::thread::spawn(|| {
            std::thread::sleep(Duration::from_millis(300));
            crate::signal::raise(crate::signal::SIGTERM);
        });
        let start = std::time::Instant::now();
        let recorded = (0..10_000 * BLOCK).try_for_each(|k| {
            sink.record(&Row {
                time: k as f64,
                joints: vec![crate::experiment::JointRow::default()],
                ..Row::default()
            })
        });
        let error = recorded.expect_err("the writes stall");
        assert!(
            error.to_string().contains("stopped taking writes"),
            "{error}"
        );
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{:?}",
            start.elapsed()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
