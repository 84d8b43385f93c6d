//! The thread-local last-error message: a fixed buffer, so that writing it allocates nothing
//! (a refused input in a real-time loop stays real-time safe).

use std::cell::RefCell;
use std::ffi::c_char;
use std::fmt;

use crate::Status;

/// Bytes of a message, its NUL included; a longer one is cut at a character boundary.
const CAPACITY: usize = 1024;

#[repr(C)] // `bytes` first: `tddob_last_error` points at it
struct Message {
    bytes: [u8; CAPACITY],
    len: usize,
}

impl fmt::Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = CAPACITY - 1 - self.len;
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.bytes[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        Ok(())
    }
}

thread_local! {
    // Const-initialised and without a destructor: a plain TLS slot, no lazy allocation.
    static LAST: RefCell<Message> = const {
        RefCell::new(Message {
            bytes: [0; CAPACITY],
            len: 0,
        })
    };
}

/// Sets this thread's last error to `message` and returns `status`.
pub(crate) fn fail(status: Status, message: fmt::Arguments<'_>) -> Status {
    LAST.with_borrow_mut(|m| {
        m.len = 0;
        let _ = fmt::write(m, message);
        m.bytes[m.len] = 0;
    });
    status
}

/// The message of the last call on this thread that did not return `TDDOB_OK` (UTF-8,
/// NUL-terminated, at most 1023 bytes), or `""`. The pointer stays valid for the thread's
/// life; the text changes at its next failing call.
#[no_mangle]
pub extern "C" fn tddob_last_error() -> *const c_char {
    LAST.with(|m| m.as_ptr().cast::<u8>().cast())
}

/// The last error of this thread, for Rust callers (tests).
pub fn last_error() -> String {
    LAST.with_borrow(|m| String::from_utf8_lossy(&m.bytes[..m.len]).into_owned())
}
