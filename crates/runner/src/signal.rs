//! Signals: Ctrl-C (SIGINT) and SIGTERM (what Slurm and Kubernetes send) both end a run at
//! the next sample with its outputs written, through the [`StopToken`] the command was given
//! ([`install`] takes it). The exit code says which: 130 for SIGINT, 143 for SIGTERM.
//!
//! Waits on the disk or a viewer ([`wait`]) are bounded, and a signal that arrives while one
//! waits cuts it short: a stalled disk never keeps a run from ending.

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use tddob_lab::StopToken;

/// SIGINT's number.
pub const SIGINT: i32 = 2;
/// SIGTERM's number (the same on Linux and macOS).
pub const SIGTERM: i32 = 15;

/// Signals received so far.
static COUNT: AtomicU64 = AtomicU64::new(0);
/// The command has nothing to stop gracefully (it never looks at the interrupt): a signal
/// ends the process at once.
static AT_ONCE: AtomicBool = AtomicBool::new(false);
/// The last signal received, 0 for none.
static LAST: AtomicI32 = AtomicI32::new(0);
/// The token a signal stops: the one the process's command was given.
static TOKEN: OnceLock<StopToken> = OnceLock::new();

/// Records `signal` and asks the command's runs to stop at their next sample.
pub fn raise(signal: i32) {
    LAST.store(signal, Ordering::SeqCst);
    COUNT.fetch_add(1, Ordering::SeqCst);
    // `get` and `stop` are atomic loads and stores: async-signal-safe.
    if let Some(token) = TOKEN.get() {
        token.stop();
    }
}

/// Makes a signal end the process at once (exit 128 + the signal), for commands that write
/// nothing a signal should wait for (`inspect`, `plot`, `merge`).
pub fn exit_at_once() {
    AT_ONCE.store(true, Ordering::SeqCst);
}

/// True when a signal ends the process at once.
pub fn at_once() -> bool {
    AT_ONCE.load(Ordering::SeqCst)
}

/// How many signals arrived so far.
pub fn count() -> u64 {
    COUNT.load(Ordering::SeqCst)
}

/// The last signal received, if any.
pub fn last() -> Option<i32> {
    match LAST.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The exit code of an interrupted command: 128 + the signal (130 for Ctrl-C, 143 for
/// SIGTERM); 130 when the interrupt came another way.
pub fn exit_code() -> u8 {
    match last() {
        Some(SIGTERM) => 143,
        _ => 130,
    }
}

#[cfg(unix)]
mod unix {
    use std::os::raw::c_int;

    extern "C" {
        fn signal(signum: c_int, handler: extern "C" fn(c_int)) -> usize;
        fn _exit(status: c_int) -> !;
    }

    /// `SIG_ERR`.
    const ERROR: usize = usize::MAX;

    extern "C" fn on_signal(signum: c_int) {
        // Only atomics and `_exit` here: they are async-signal-safe.
        if super::at_once() {
            // SAFETY: `_exit` is async-signal-safe and ends the process.
            unsafe { _exit(128 + signum) }
        }
        super::raise(signum);
    }

    pub fn install() -> std::io::Result<()> {
        for signum in [super::SIGINT, super::SIGTERM] {
            // SAFETY: `on_signal` only stores to atomics, which is async-signal-safe, and
            // `signal` is the C library's (BSD semantics on glibc, musl and macOS: the handler
            // stays installed and interrupted reads and writes restart).
            let previous = unsafe { signal(signum, on_signal) };
            if previous == ERROR {
                let e = std::io::Error::last_os_error();
                return Err(std::io::Error::new(
                    e.kind(),
                    format!("signal {signum}: {e}"),
                ));
            }
        }
        Ok(())
    }
}

/// Installs the handlers of SIGINT and SIGTERM (Ctrl-C and Ctrl-Break elsewhere), which stop
/// `token`.
pub fn install(token: &StopToken) -> std::io::Result<()> {
    let _ = TOKEN.set(token.clone());
    #[cfg(unix)]
    {
        unix::install()
    }
    #[cfg(not(unix))]
    {
        ctrlc::set_handler(|| {
            if at_once() {
                std::process::exit(128 + SIGINT);
            }
            raise(SIGINT)
        })
        .map_err(std::io::Error::other)
    }
}

/// How long a wait goes on once a signal arrived during it.
pub const GRACE: Duration = Duration::from_secs(3);

/// The longest wait once a signal has arrived (before the wait began): the run is ending, and
/// what has not reached the disk by then will not (Slurm's default grace before SIGKILL).
pub const AFTER_SIGNAL: Duration = Duration::from_secs(30);

/// Polls `ready` until it gives a value, for at most `limit` ([`AFTER_SIGNAL`] once a signal
/// arrived); a signal arriving during the wait cuts it to [`GRACE`] from then on. `None` when
/// it gave up.
pub fn wait<T>(limit: Duration, mut ready: impl FnMut(Duration) -> Option<T>) -> Option<T> {
    let start = Instant::now();
    let signals = count();
    let limit = if signals > 0 {
        limit.min(AFTER_SIGNAL)
    } else {
        limit
    };
    let mut signalled: Option<Instant> = None;
    loop {
        // `ready` may block for the step itself (a receive with a timeout).
        if let Some(value) = ready(Duration::from_millis(10)) {
            return Some(value);
        }
        if signalled.is_none() && count() != signals {
            signalled = Some(Instant::now());
        }
        let out_of_time =
            start.elapsed() >= limit || signalled.is_some_and(|since| since.elapsed() >= GRACE);
        if out_of_time {
            return None;
        }
    }
}
