//! Latency of one `tddob_controller_step` and one `tddob_estimator_update` through the C ABI,
//! each call timed on its own over 10⁶ calls: median, p99, p99.9, p99.99 and max. Means hide
//! what a 1 kHz loop feels (a miss is one late sample), so this is not a criterion bench.
//!
//! Run: `cargo bench -p tddob-capi --bench latency --profile dev -- [--calls N] [--load K]
//! [--paced]` (`--load K` spins K busy threads that stream through 64 MiB while it measures, to
//! load the other cores and the memory bus as a parallel build does; `--paced` sleeps to the
//! next 1 ms deadline before each call, as a 1 kHz loop does, instead of calling back to back).

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use tddob_capi::controller::*;
use tddob_capi::estimator::*;
use tddob_capi::{tddob_last_error, Controller, Estimator, Status};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn check(status: Status) {
    if status != Status::TddobOk {
        let message = unsafe { std::ffi::CStr::from_ptr(tddob_last_error()) };
        panic!("{status:?}: {}", message.to_string_lossy());
    }
}

fn scene(path: &str) -> std::ffi::CString {
    let p = repo().join(path);
    std::ffi::CString::new(p.to_str().expect("UTF-8 path")).expect("no NUL")
}

/// Nanoseconds per call, sorted.
struct Figures(Vec<u64>);

impl Figures {
    fn at(&self, p: f64) -> u64 {
        let i = ((self.0.len() - 1) as f64 * p).round() as usize;
        self.0[i]
    }

    fn report(mut self, what: &str, timer: u64, preempted: Option<u64>) {
        self.0.sort_unstable();
        let mean = self.0.iter().sum::<u64>() as f64 / self.0.len() as f64;
        println!(
            "{what:<58} median {:>6} ns  p99 {:>6} ns  p99.9 {:>6} ns  p99.99 {:>8} ns  max {:>8} ns  mean {mean:>6.0} ns  (timer {timer} ns; preempted {} times)",
            self.at(0.5),
            self.at(0.99),
            self.at(0.999),
            self.at(0.9999),
            self.0.last().copied().unwrap_or(0),
            preempted.map_or("?".to_string(), |p| p.to_string()),
        );
    }
}

/// This thread's involuntary context switches so far (Linux), the preemptions that make a
/// latency tail on a loaded machine.
fn preemptions() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/thread-self/status").ok()?;
    let line = status
        .lines()
        .find(|l| l.starts_with("nonvoluntary_ctxt_switches:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// A measured sinusoidal motion of `n` joints at sample k: q, q̇, q̈ and the reference.
#[allow(clippy::needless_range_loop)] // one index into several signals
fn inputs(k: usize, n: usize, out: &mut [Vec<f64>; 6]) {
    let t = k as f64 * 1e-3;
    for j in 0..n {
        let w = 1.0 + 0.3 * j as f64;
        out[0][j] = 0.3 * (w * t).sin() - 0.2;
        out[1][j] = 0.3 * w * (w * t).cos();
        out[2][j] = -0.3 * w * w * (w * t).sin();
        out[3][j] = 0.3 * (w * t).sin();
        out[4][j] = 0.3 * w * (w * t).cos();
        out[5][j] = 0.0;
    }
}

/// The median cost of reading the clock twice, ns: what every figure includes.
fn timer_cost() -> u64 {
    let mut d: Vec<u64> = (0..100_000)
        .map(|_| {
            let start = Instant::now();
            black_box(());
            start.elapsed().as_nanos() as u64
        })
        .collect();
    d.sort_unstable();
    d[d.len() / 2]
}

/// Sleeps to the next 1 ms deadline after `start` when pacing.
fn pace(paced: bool, start: Instant, k: usize) {
    if paced {
        let deadline = start + std::time::Duration::from_millis(k as u64 + 1);
        if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
}

fn bench_controller(what: &str, c: *mut Controller, calls: usize, timer: u64, paced: bool) {
    let n = unsafe { tddob_controller_joints(c) };
    let mut x: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
    let mut tau = vec![0.0; n];
    let mut times = Vec::with_capacity(calls);
    let before = preemptions();
    let began = Instant::now();
    for k in 0..calls {
        inputs(k, n, &mut x);
        pace(paced, began, k);
        let start = Instant::now();
        let status = unsafe {
            tddob_controller_step(
                c,
                n,
                x[0].as_ptr(),
                x[1].as_ptr(),
                x[2].as_ptr(),
                x[3].as_ptr(),
                x[4].as_ptr(),
                x[5].as_ptr(),
                tau.as_mut_ptr(),
            )
        };
        times.push(start.elapsed().as_nanos() as u64);
        check(status);
        black_box(&tau);
    }
    let preempted = before.zip(preemptions()).map(|(b, a)| a - b);
    Figures(times).report(what, timer, preempted);
    unsafe { tddob_controller_free(c) };
}

fn bench_estimator(what: &str, e: *mut Estimator, calls: usize, timer: u64, paced: bool) {
    let n = unsafe { tddob_estimator_joints(e) };
    let mut x: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
    let mut tau_ext = vec![0.0; n];
    let mut times = Vec::with_capacity(calls);
    let before = preemptions();
    let began = Instant::now();
    for k in 0..calls {
        inputs(k, n, &mut x);
        pace(paced, began, k);
        let start = Instant::now();
        let status = unsafe {
            tddob_estimator_update(
                e,
                n,
                x[0].as_ptr(),
                x[1].as_ptr(),
                x[2].as_ptr(),
                tau_ext.as_mut_ptr(),
            )
        };
        times.push(start.elapsed().as_nanos() as u64);
        check(status);
        black_box(&tau_ext);
    }
    let preempted = before.zip(preemptions()).map(|(b, a)| a - b);
    Figures(times).report(what, timer, preempted);
    unsafe { tddob_estimator_free(e) };
}

/// `k` threads that stream through 64 MiB each until `stop`.
fn load(k: usize, stop: &Arc<AtomicBool>) -> Vec<std::thread::JoinHandle<()>> {
    (0..k)
        .map(|_| {
            let stop = Arc::clone(stop);
            std::thread::spawn(move || {
                let mut buffer = vec![1u64; 8 << 20];
                while !stop.load(Ordering::Relaxed) {
                    for (i, v) in buffer.iter_mut().enumerate() {
                        *v = v.wrapping_mul(6364136223846793005).wrapping_add(i as u64);
                    }
                    black_box(&buffer);
                }
            })
        })
        .collect()
}

fn argument(args: &[String], name: &str, default: usize) -> usize {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map_or(default, |v| v.parse().expect("a count"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let calls = argument(&args, "--calls", 1_000_000);
    let busy = argument(&args, "--load", 0);
    let paced = args.iter().any(|a| a == "--paced");
    let stop = Arc::new(AtomicBool::new(false));
    let loaders = load(busy, &stop);
    let timer = timer_cost();
    println!(
        "{calls} calls each, {}, {busy} busy thread(s) beside; figures include the timer",
        if paced {
            "one per 1 ms"
        } else {
            "back to back"
        }
    );

    let (kp, kd, m) = ([400.0; 7], [40.0; 7], [0.5; 7]);
    let mut params = tddob_controller_params_default();
    params.variant = c"td-delayed".as_ptr();
    params.joints = 7;
    params.kp = kp.as_ptr();
    params.kd = kd.as_ptr();
    params.nominal_inertia = m.as_ptr();
    params.q_filter_order = 2;
    params.q_filter_bandwidth = 200.0;
    let mut c = null_mut();
    check(unsafe { tddob_controller_new(&params, &mut c) });
    bench_controller(
        "controller_step, 7 joints, td-delayed + 2nd-order Q",
        c,
        calls,
        timer,
        paced,
    );

    let path = scene("scenes/arms/panda-payload.toml");
    let mut c = null_mut();
    check(unsafe { tddob_controller_from_scene(path.as_ptr(), null(), 0, &mut c) });
    bench_controller(
        "controller_step, Panda (panda-payload.toml)",
        c,
        calls,
        timer,
        paced,
    );

    let path = scene("scenes/arms/panda-collision.toml");
    let mut e = null_mut();
    check(unsafe { tddob_estimator_from_scene(path.as_ptr(), null(), 0, &mut e) });
    bench_estimator(
        "estimator_update, Panda momentum observer (URDF model)",
        e,
        calls,
        timer,
        paced,
    );

    let set = [c"estimator.type=\"td-dob\"".as_ptr()];
    let mut e = null_mut();
    check(unsafe { tddob_estimator_from_scene(path.as_ptr(), set.as_ptr(), 1, &mut e) });
    bench_estimator(
        "estimator_update, Panda TD-DOB measurement (URDF RNEA)",
        e,
        calls,
        timer,
        paced,
    );

    stop.store(true, Ordering::Relaxed);
    for l in loaders {
        let _ = l.join();
    }
}
