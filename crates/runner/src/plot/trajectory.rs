//! A run's `trajectory.csv` as `tddob plot` draws it: the rows inside the window, at most
//! [`MAX_POINTS`] per column. A longer run is read in buckets of consecutive rows, each kept as
//! its column's smallest and largest value (in the order they came), so a figure keeps every
//! extreme and its memory stays bounded whatever the length of the run.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Argument, Error};

/// Most points per column: four per pixel column of a figure.
pub const MAX_POINTS: usize = 4000;

/// Longest line of a trajectory read, bytes: a row of the widest arm tddob simulates (256
/// joints, every signal, 24 characters a number) takes about 200 KiB. The CSV reader holds a
/// whole record, so a longer line (one 1 GiB field, or 1 GiB of NULs without a newline) is
/// refused when it passes the bound, before it is held.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Most columns of a trajectory read: t and 32 signals for each of 256 joints. Each column
/// keeps at most [`MAX_POINTS`] values, so a trajectory takes at most 8 KiB × this in memory.
pub const MAX_COLUMNS: usize = 1 + 32 * tddob_model::MAX_LINKS;

/// Most rows of a trajectory read: one per control sample of the longest run
/// ([`tddob_lab::scene::check::MAX_SAMPLES`]) and the first.
pub const MAX_ROWS: usize = tddob_lab::scene::check::MAX_SAMPLES as usize + 1;

/// A reader that fails once a line passes [`MAX_LINE_BYTES`].
struct LineCap<R> {
    inner: R,
    /// Bytes since the last newline.
    line: usize,
}

impl<R: std::io::Read> std::io::Read for LineCap<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        let read = &buf[..n];
        // Lines inside one read are shorter than the read; only the first and the last can
        // continue a long one.
        let (first, last) = (
            read.iter().position(|&b| b == b'\n'),
            read.iter().rposition(|&b| b == b'\n'),
        );
        let through = self.line + first.unwrap_or(n);
        if through > MAX_LINE_BYTES {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "a line is longer than the limit of {} MiB: not a tddob trajectory",
                    MAX_LINE_BYTES >> 20
                ),
            ));
        }
        self.line = last.map_or(through, |l| n - 1 - l);
        Ok(n)
    }
}

type CsvReader = csv::Reader<LineCap<std::fs::File>>;

/// A `trajectory.csv` in memory: column name → values (decimated as the module says).
pub(super) struct Trajectory {
    pub t: Vec<f64>,
    pub columns: BTreeMap<String, Vec<f64>>,
    pub joints: Vec<String>,
}

/// A CSV that could not be read: its I/O error, or the CSV reader's (as the source of one).
fn unreadable(path: &Path, e: csv::Error) -> Error {
    Error::unread(path, None, std::io::Error::from(e).into())
}

/// The header, after checking the file is a tddob trajectory.
fn header(path: &Path) -> Result<(CsvReader, Vec<String>), Error> {
    if let Some(why) = tddob_model::files::not_a_file(path) {
        return Err(Error::unread(path, None, why.into()));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::unread(path, None, e.into()))?;
    let mut reader = csv::Reader::from_reader(LineCap {
        inner: file,
        line: 0,
    });
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| unreadable(path, e))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.first().map(String::as_str) != Some("t") {
        return Err(Error::bad_input(
            path,
            "not a tddob trajectory (first column is not t)",
        ));
    }
    if header.len() > MAX_COLUMNS {
        return Err(Error::bad_input(
            path,
            format!(
                "{} columns, more than the limit of {MAX_COLUMNS}: not a tddob trajectory",
                header.len()
            ),
        ));
    }
    Ok((reader, header))
}

/// Every row's values, in order, each row checked to be numbers.
fn rows<'a>(
    reader: &'a mut CsvReader,
    header: &'a [String],
    path: &'a Path,
) -> impl Iterator<Item = Result<Vec<f64>, Error>> + 'a {
    reader.records().enumerate().map(move |(line, record)| {
        let record = record.map_err(|e| unreadable(path, e))?;
        record
            .iter()
            .enumerate()
            .take(header.len())
            .map(|(k, field)| {
                field.parse().map_err(|_| {
                    Error::bad_input(
                        path,
                        format!(
                            "row {}: `{field}` in column {} is not a number",
                            line + 2,
                            header[k]
                        ),
                    )
                })
            })
            .collect()
    })
}

fn inside(t: f64, window: Option<(f64, f64)>) -> bool {
    window.is_none_or(|(a, b)| t >= a && t <= b)
}

/// One bucket of rows being read: per column the first and last row's t, and the smallest and
/// largest value with which came first.
struct Bucket {
    t: [f64; 2],
    /// Per column (after t): (min, max, min came first).
    values: Vec<(f64, f64, bool)>,
}

impl Bucket {
    fn new(row: &[f64]) -> Self {
        Bucket {
            t: [row[0], row[0]],
            values: row[1..].iter().map(|v| (*v, *v, true)).collect(),
        }
    }

    fn add(&mut self, row: &[f64]) {
        self.t[1] = row[0];
        for ((lo, hi, min_first), v) in self.values.iter_mut().zip(&row[1..]) {
            if *v < *lo {
                *lo = *v;
                *min_first = false;
            }
            if *v > *hi {
                *hi = *v;
                *min_first = true;
            }
        }
    }

    /// The bucket as two points per column.
    fn flush(&self, t: &mut Vec<f64>, columns: &mut [Vec<f64>]) {
        t.extend(self.t);
        for (column, (lo, hi, min_first)) in columns.iter_mut().zip(&self.values) {
            column.extend(if *min_first { [*lo, *hi] } else { [*hi, *lo] });
        }
    }
}

/// The rows of `path` inside `window` (all rows without one), at most [`MAX_POINTS`] per
/// column: read twice, once to count them and once to keep them.
pub(super) fn read_trajectory(
    path: &Path,
    window: Option<(f64, f64)>,
) -> Result<Trajectory, Error> {
    let (mut reader, names) = header(path)?;
    let (mut total, mut count, mut first, mut last) = (0usize, 0usize, None, f64::NAN);
    for row in rows(&mut reader, &names, path) {
        let row = row?;
        total += 1;
        if total > MAX_ROWS {
            return Err(Error::bad_input(
                path,
                format!(
                    "more than {MAX_ROWS} rows, more than a run writes: not a tddob trajectory"
                ),
            ));
        }
        let t = row.first().copied().unwrap_or(f64::NAN);
        first = first.or(Some(t));
        last = t;
        count += usize::from(inside(t, window));
    }
    let Some(first) = first else {
        return Err(Error::bad_input(
            path,
            "holds no rows (a header only): there is nothing to draw",
        ));
    };
    if count == 0 {
        let (a, b) = window.unwrap_or_default();
        return Err(Error::argument(
            Argument::Window,
            Some(format!("{a},{b}")),
            format!(
                "holds no sample of {} (t = {first} … {last} s): the figure would be empty",
                path.display()
            ),
        ));
    }
    let per_bucket = count.div_ceil(MAX_POINTS / 2).max(1);
    let (mut reader, names) = header(path)?;
    let mut t = Vec::new();
    let mut columns = vec![Vec::new(); names.len().saturating_sub(1)];
    let mut bucket: Option<(Bucket, usize)> = None;
    // The rows counted, no more: a file that grows meanwhile keeps its bound.
    for row in rows(&mut reader, &names, path).take(total) {
        let row = row?;
        if row.len() != names.len() || !inside(row[0], window) {
            continue;
        }
        if per_bucket == 1 {
            t.push(row[0]);
            for (column, v) in columns.iter_mut().zip(&row[1..]) {
                column.push(*v);
            }
            continue;
        }
        match &mut bucket {
            Some((b, n)) if *n < per_bucket => {
                b.add(&row);
                *n += 1;
            }
            _ => {
                if let Some((b, _)) = &bucket {
                    b.flush(&mut t, &mut columns);
                }
                bucket = Some((Bucket::new(&row), 1));
            }
        }
    }
    if let Some((b, _)) = &bucket {
        b.flush(&mut t, &mut columns);
    }
    let joints = names
        .iter()
        .filter_map(|h| h.strip_prefix("q.").map(str::to_string))
        .collect();
    let columns = names.into_iter().skip(1).zip(columns).collect();
    Ok(Trajectory { t, columns, joints })
}

impl Trajectory {
    /// (t, column) inside the window.
    pub(super) fn series(&self, column: &str, window: Option<(f64, f64)>) -> (Vec<f64>, Vec<f64>) {
        let Some(values) = self.columns.get(column) else {
            return (Vec::new(), Vec::new());
        };
        self.t
            .iter()
            .zip(values)
            .filter(|(t, _)| window.is_none_or(|(a, b)| **t >= a && **t <= b))
            .map(|(t, v)| (*t, *v))
            .unzip()
    }

    /// The tracking error column `e.<joint>` (wrapped on a continuous joint, as the metrics
    /// and the recording have it).
    pub(super) fn error(&self, joint: &str, window: Option<(f64, f64)>) -> (Vec<f64>, Vec<f64>) {
        self.series(&format!("e.{joint}"), window)
    }

    /// RMS e of the points kept (every row of a run within [`MAX_POINTS`] / 2 rows; a longer
    /// run's extremes weigh more): what picks the joints to draw.
    pub(super) fn rms_error(&self, joint: &str) -> f64 {
        let (_, e) = self.error(joint, None);
        (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::{read_trajectory, MAX_POINTS};

    /// A trajectory of `rows` rows at 1 ms: `e.j` is a slow sine with one spike of +5 at row
    /// 77 777 and one of −3 at row 12 345.
    fn file(rows: usize) -> std::path::PathBuf {
        let path =
            std::env::temp_dir().join(format!("tddob-plot-{rows}-{}.csv", std::process::id()));
        let mut text = String::from("t,q.j,e.j\n");
        for k in 0..rows {
            let e = match k {
                77_777 => 5.0,
                12_345 => -3.0,
                _ => (k as f64 * 1e-3).sin(),
            };
            text.push_str(&format!("{},{},{e}\n", k as f64 * 1e-3, k));
        }
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_long_run_is_read_in_buckets_that_keep_every_extreme() {
        let path = file(100_000);
        let whole = read_trajectory(&path, None).unwrap();
        let e = &whole.columns["e.j"];
        assert!(
            e.len() <= MAX_POINTS && e.len() >= MAX_POINTS - 2,
            "{}",
            e.len()
        );
        assert_eq!(e.len(), whole.t.len());
        assert_eq!(e.iter().copied().fold(f64::MIN, f64::max), 5.0);
        assert_eq!(e.iter().copied().fold(f64::MAX, f64::min), -3.0);
        assert!(whole.t.windows(2).all(|w| w[0] <= w[1]), "t in order");
        // A window is read at full resolution when it holds few rows.
        let part = read_trajectory(&path, Some((77.0, 78.0))).unwrap();
        assert_eq!(part.t.len(), 1001);
        assert_eq!(part.columns["q.j"][0], 77_000.0);
        // A short run is every row, as it is.
        let short = file(1000);
        let all = read_trajectory(&short, None).unwrap();
        assert_eq!(all.t.len(), 1000);
        assert_eq!(all.columns["q.j"][999], 999.0);
        for p in [path, short] {
            let _ = std::fs::remove_file(p);
        }
    }
}
