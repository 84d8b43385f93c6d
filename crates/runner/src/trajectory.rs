//! `trajectory.csv`: one row per control sample, `t` then nine columns per joint.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::Error;
use tddob_sim::Plant;

use crate::experiment::{JointRow, RowSink};

/// Column names per joint, in order (`q.<joint>`, `qd.<joint>`, ...).
pub const JOINT_COLUMNS: [&str; 9] = [
    "q",
    "qd",
    "qdd",
    "q_ref",
    "tau",
    "d_hat",
    "d_lumped",
    "tau_ext",
    "tau_ext_hat",
];

/// Streams rows to a CSV file. Numbers are written in their shortest round-trip form (ryu),
/// so equal files mean bit-identical runs. The header goes through the csv crate (a joint name
/// may need quoting); the rows are numbers only and are written straight into the buffer.
pub struct CsvSink {
    path: PathBuf,
    writer: BufWriter<File>,
    number: ryu::Buffer,
    /// One row, reused.
    line: Vec<u8>,
}

impl CsvSink {
    pub fn create(path: &Path, joints: &[String]) -> Result<Self, Error> {
        let file =
            File::create(path).map_err(|e| Error::io(path, format!("cannot create: {e}")))?;
        let mut writer = BufWriter::with_capacity(1 << 16, file);
        let header = std::iter::once("t".to_string()).chain(
            joints
                .iter()
                .flat_map(|j| JOINT_COLUMNS.iter().map(move |c| format!("{c}.{j}"))),
        );
        {
            let mut csv = csv::Writer::from_writer(&mut writer);
            csv.write_record(header).map_err(|e| Error::io(path, e))?;
            csv.flush().map_err(|e| Error::io(path, e))?;
        }
        Ok(CsvSink {
            path: path.to_path_buf(),
            writer,
            number: ryu::Buffer::new(),
            line: Vec::with_capacity(64 * (1 + JOINT_COLUMNS.len() * joints.len())),
        })
    }

    /// Flushes everything written so far.
    pub fn finish(mut self) -> Result<(), Error> {
        self.writer.flush().map_err(|e| Error::io(&self.path, e))
    }
}

impl RowSink for CsvSink {
    fn record(&mut self, time: f64, joints: &[JointRow], _plant: &dyn Plant) -> Result<(), Error> {
        let values = joints.iter().flat_map(|r| {
            [
                r.q,
                r.qd,
                r.qdd,
                r.q_ref,
                r.tau,
                r.d_hat,
                r.d_lumped,
                r.tau_ext,
                r.tau_ext_hat,
            ]
        });
        self.line.clear();
        for (i, v) in std::iter::once(time).chain(values).enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            self.line
                .extend_from_slice(self.number.format(v).as_bytes());
        }
        self.line.push(b'\n');
        self.writer
            .write_all(&self.line)
            .map_err(|e| Error::io(&self.path, e))
    }
}
