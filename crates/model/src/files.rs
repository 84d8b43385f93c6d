//! Reading the files a model or a scene names: regular files only (a FIFO would block the
//! read, a folder or a terminal is no file), within a stated size.

use std::path::Path;

/// What a path is when it is no regular file tddob reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NotAFile {
    Folder,
    /// A FIFO (named pipe): its read waits for a writer that may never come.
    Fifo,
    Socket,
    BlockDevice,
    /// A terminal: its read would wait for typing.
    Terminal,
    /// Anything else that is not a regular file.
    Other,
}

impl std::fmt::Display for NotAFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self {
            NotAFile::Folder => return f.write_str("is a folder, not a file"),
            NotAFile::Fifo => "is a FIFO (named pipe), not a regular file",
            NotAFile::Socket => "is a socket, not a regular file",
            NotAFile::BlockDevice => "is a block device, not a regular file",
            NotAFile::Terminal => "is a terminal, not a regular file",
            NotAFile::Other => "is not a regular file",
        };
        write!(f, "{what}; tddob reads only files")
    }
}

/// Why a file was not read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The operating system's error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    NotAFile(NotAFile),
    /// Not a regular file ([`read_bytes`] reads nothing else).
    #[error("not a regular file")]
    NotRegular,
    /// Its size, bytes, past `limit`.
    #[error("{size} bytes, larger than the limit of {} MiB", limit >> 20)]
    TooLarge { size: u64, limit: u64 },
    /// It grew past `limit` bytes while it was read.
    #[error("larger than the limit of {} MiB", limit >> 20)]
    Grew { limit: u64 },
    #[error("not UTF-8 text")]
    NotUtf8,
}

/// Why tddob does not read `path`, if it does not: a FIFO, a socket, a block device, a
/// terminal or a folder. `None` for regular files and the other character devices (which
/// [`read_bytes`] then refuses as not regular), and when `path` cannot be examined: reading it
/// then says why.
pub fn not_a_file(path: &Path) -> Option<NotAFile> {
    let meta = std::fs::metadata(path).ok()?;
    let kind = meta.file_type();
    if kind.is_file() {
        return None;
    }
    if kind.is_dir() {
        return Some(NotAFile::Folder);
    }
    #[cfg(unix)]
    {
        use std::io::IsTerminal;
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return Some(NotAFile::Fifo);
        }
        if kind.is_socket() {
            return Some(NotAFile::Socket);
        }
        if kind.is_block_device() {
            return Some(NotAFile::BlockDevice);
        }
        if kind.is_char_device() {
            return match std::fs::File::open(path) {
                Ok(f) if f.is_terminal() => Some(NotAFile::Terminal),
                _ => None,
            };
        }
    }
    Some(NotAFile::Other)
}

/// The bytes of the regular file `path`, refused past `limit` bytes (checked on its size
/// before reading) and for anything but a regular file (a FIFO would block the read).
pub fn read_bytes(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    use std::io::Read;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(ReadError::NotRegular);
    }
    if meta.len() > limit {
        return Err(ReadError::TooLarge {
            size: meta.len(),
            limit,
        });
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path).and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::Grew { limit });
    }
    Ok(bytes)
}

/// Reads a UTF-8 text file of at most `limit` bytes.
pub fn read_text(path: &Path, limit: u64) -> Result<String, ReadError> {
    String::from_utf8(read_bytes(path, limit)?).map_err(|_| ReadError::NotUtf8)
}

/// The text of `path`, refused with what it is unless it is a file ([`not_a_file`]), and at
/// most `limit` bytes.
pub fn read_file(path: &Path, limit: u64) -> Result<String, ReadError> {
    if let Some(what) = not_a_file(path) {
        return Err(what.into());
    }
    read_text(path, limit)
}

impl From<NotAFile> for ReadError {
    fn from(what: NotAFile) -> Self {
        ReadError::NotAFile(what)
    }
}
