//! The real-time promise of the C ABI: after construction, `tddob_controller_step` and
//! `tddob_estimator_update` allocate nothing, in every variant and estimator kind, from
//! parameters and from scenes, and on their error paths too. A counting global allocator
//! counts what the calling thread allocates while a loop runs.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::hint::black_box;
use std::path::Path;
use std::ptr::{null, null_mut};

use tddob_capi::controller::*;
use tddob_capi::estimator::*;
use tddob_capi::{last_error, Controller, Estimator, Status};

struct Counting;

thread_local! {
    // Per thread: the test harness runs other tests (and their counts) beside. Const-
    // initialised cells, so the allocator may read them without allocating.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

// SAFETY: every call goes to the system allocator unchanged; counting has no side effect on it.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations and frees of this thread while `work` runs.
fn counted(work: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    work();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

const CALLS: usize = 20_000;

fn ok(status: Status) {
    assert_eq!(status, Status::TddobOk, "{}", last_error());
}

fn scene(path: &str) -> CString {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    CString::new(p.to_str().unwrap()).unwrap()
}

/// A motion of `n` joints at sample k: q, q̇, q̈, q_ref, q̇_ref, q̈_ref, τ_ext.
#[allow(clippy::needless_range_loop)] // one index into several signals
fn motion(k: usize, n: usize, x: &mut [Vec<f64>; 7]) {
    let t = k as f64 * 1e-3;
    for j in 0..n {
        let w = 2.0 + j as f64;
        x[0][j] = 0.2 * (w * t).sin();
        x[1][j] = 0.2 * w * (w * t).cos();
        x[2][j] = -0.2 * w * w * (w * t).sin();
        x[3][j] = 0.25 * (w * t).sin();
        x[4][j] = 0.25 * w * (w * t).cos();
        x[5][j] = -0.25 * w * w * (w * t).sin();
        x[6][j] = if t > 0.5 { 3.0 } else { 0.0 };
    }
}

/// Allocations over `CALLS` steps of `c` (every status OK), the scene's reference when
/// `scene_reference`.
fn steps(c: *mut Controller, scene_reference: bool) -> usize {
    let n = unsafe { tddob_controller_joints(c) };
    let mut x: [Vec<f64>; 7] = std::array::from_fn(|_| vec![0.0; n]);
    let mut tau = vec![0.0; n];
    let mut statuses = Vec::with_capacity(CALLS);
    let count = counted(|| {
        for k in 0..CALLS {
            motion(k, n, &mut x);
            let q_ref = if scene_reference {
                null()
            } else {
                x[3].as_ptr()
            };
            statuses.push(unsafe {
                tddob_controller_step_ext(
                    c,
                    n,
                    x[0].as_ptr(),
                    x[1].as_ptr(),
                    x[2].as_ptr(),
                    q_ref,
                    x[4].as_ptr(),
                    x[5].as_ptr(),
                    x[1].as_ptr(),
                    x[6].as_ptr(),
                    tau.as_mut_ptr(),
                )
            });
            black_box(&tau);
        }
    });
    assert!(
        statuses.iter().all(|s| *s == Status::TddobOk),
        "{}",
        last_error()
    );
    assert!(tau.iter().all(|t| t.is_finite() && *t != 0.0), "{tau:?}");
    unsafe { tddob_controller_free(c) };
    count
}

fn updates(e: *mut Estimator) -> usize {
    let n = unsafe { tddob_estimator_joints(e) };
    let mut x: [Vec<f64>; 7] = std::array::from_fn(|_| vec![0.0; n]);
    let mut tau_ext = vec![0.0; n];
    let mut statuses = Vec::with_capacity(CALLS);
    let count = counted(|| {
        for k in 0..CALLS {
            motion(k, n, &mut x);
            statuses.push(unsafe {
                tddob_estimator_update(
                    e,
                    n,
                    x[0].as_ptr(),
                    x[1].as_ptr(),
                    x[5].as_ptr(),
                    tau_ext.as_mut_ptr(),
                )
            });
            black_box(&tau_ext);
        }
    });
    assert!(
        statuses.iter().all(|s| *s == Status::TddobOk),
        "{}",
        last_error()
    );
    assert!(
        tau_ext.iter().all(|t| t.is_finite() && *t != 0.0),
        "{tau_ext:?}"
    );
    unsafe { tddob_estimator_free(e) };
    count
}

fn from_parameters(variant: &std::ffi::CStr, q_filter_order: u8) -> *mut Controller {
    let (kp, kd, m, limit) = ([400.0; 3], [40.0; 3], [0.8, 0.5, 0.3], [30.0; 3]);
    let mut p = tddob_controller_params_default();
    p.variant = variant.as_ptr();
    p.joints = 3;
    p.kp = kp.as_ptr();
    p.kd = kd.as_ptr();
    p.nominal_inertia = m.as_ptr();
    p.torque_limit = limit.as_ptr();
    p.q_filter_order = q_filter_order;
    p.q_filter_bandwidth = 150.0;
    p.switch_on_time = 0.3;
    let mut c = null_mut();
    ok(unsafe { tddob_controller_new(&p, &mut c) });
    c
}

#[test]
fn the_counter_counts_what_this_thread_allocates() {
    // The check below would catch an allocation: one Vec is one allocation and one free.
    let n = counted(|| drop(black_box(Vec::<u8>::with_capacity(16))));
    assert_eq!(n, 2);
}

#[test]
fn every_variant_steps_without_allocating() {
    for (variant, q) in [
        (c"pd", 0),
        (c"inverse-model", 2),
        (c"td-ideal", 1),
        (c"td-delayed", 0),
        (c"td-delayed", 2),
        (c"td-direct", 1),
        (c"td-high-gain", 0),
    ] {
        let c = from_parameters(variant, q);
        assert_eq!(steps(c, false), 0, "{variant:?} with Q of order {q}");
    }
}

#[test]
fn a_scene_controller_steps_without_allocating() {
    let path = scene("scenes/arms/panda-payload.toml");
    let hold = [c"controller.initial_estimate=\"hold\"".as_ptr()];
    for (set, n_set) in [(null(), 0), (hold.as_ptr(), 1)] {
        let mut c = null_mut();
        ok(unsafe { tddob_controller_from_scene(path.as_ptr(), set, n_set, &mut c) });
        // With the scene's own reference (NULL q_ref), the first sample included.
        assert_eq!(steps(c, true), 0, "panda-payload, {n_set} override(s)");
    }
}

#[test]
fn every_estimator_updates_without_allocating() {
    // The URDF model (momentum terms; RNEA for the TD-DOB measurement) with collision
    // detection, and the linear model of parameters.
    let path = scene("scenes/arms/panda-collision.toml");
    let td_dob = [c"estimator.type=\"td-dob\"".as_ptr()];
    for (set, n_set) in [(null(), 0), (td_dob.as_ptr(), 1)] {
        let mut e = null_mut();
        ok(unsafe { tddob_estimator_from_scene(path.as_ptr(), set, n_set, &mut e) });
        assert_eq!(updates(e), 0, "panda-collision, {n_set} override(s)");
    }
    let (mass, damping, bandwidth, threshold) = ([1.0, 2.0], [0.5, 0.1], [50.0; 2], [1.0; 2]);
    for kind in [c"momentum", c"td-dob"] {
        let p = EstimatorParams {
            kind: kind.as_ptr(),
            joints: 2,
            mass: mass.as_ptr(),
            damping: damping.as_ptr(),
            stiffness: null(),
            bandwidth: bandwidth.as_ptr(),
            threshold: threshold.as_ptr(),
            period: 1e-3,
        };
        let mut e = null_mut();
        ok(unsafe { tddob_estimator_new(&p, &mut e) });
        assert_eq!(updates(e), 0, "{kind:?}");
    }
}

#[test]
fn refused_inputs_allocate_nothing_either() {
    // A NaN, a wrong joint count and a NULL output in the loop: each refused with its status
    // and message, written into the fixed thread-local buffer.
    let c = from_parameters(c"td-delayed", 0);
    let (mut q, qd, mut tau) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    q[1] = f64::NAN;
    let mut statuses = Vec::with_capacity(3);
    let n = counted(|| unsafe {
        let step = |joints, q: *const f64, tau: *mut f64| {
            tddob_controller_step(
                c,
                joints,
                q,
                qd.as_ptr(),
                null(),
                qd.as_ptr(),
                null(),
                null(),
                tau,
            )
        };
        statuses.push(step(3, q.as_ptr(), tau.as_mut_ptr()));
        statuses.push(step(2, q.as_ptr(), tau.as_mut_ptr()));
        statuses.push(step(3, qd.as_ptr(), null_mut()));
    });
    assert_eq!(n, 0);
    assert_eq!(
        statuses,
        [
            Status::TddobErrorNotFinite,
            Status::TddobErrorLength,
            Status::TddobErrorPointer
        ]
    );
    assert_eq!(last_error(), "tau_out: NULL");
    unsafe { tddob_controller_free(c) };
    // A sensor the variant reads, missing; a reference missing; a NaN for the estimator.
    let direct = from_parameters(c"td-direct", 0);
    let (mass, bandwidth) = ([1.0], [50.0]);
    let p = EstimatorParams {
        kind: c"momentum".as_ptr(),
        joints: 1,
        mass: mass.as_ptr(),
        damping: null(),
        stiffness: null(),
        bandwidth: bandwidth.as_ptr(),
        threshold: null(),
        period: 1e-3,
    };
    let mut e = null_mut();
    ok(unsafe { tddob_estimator_new(&p, &mut e) });
    let nan = [f64::NAN];
    let mut statuses = Vec::with_capacity(3);
    let n = counted(|| unsafe {
        let (q, qd, tau) = (qd.as_ptr(), qd.as_ptr(), tau.as_mut_ptr());
        statuses.push(tddob_controller_step(
            direct,
            3,
            q,
            qd,
            null(),
            q,
            null(),
            null(),
            tau,
        ));
        statuses.push(tddob_controller_step(
            direct,
            3,
            q,
            qd,
            q,
            null(),
            null(),
            null(),
            tau,
        ));
        statuses.push(tddob_estimator_update(e, 1, nan.as_ptr(), q, q, tau));
    });
    assert_eq!(n, 0);
    assert_eq!(
        statuses,
        [
            Status::TddobErrorPointer,
            Status::TddobErrorPointer,
            Status::TddobErrorNotFinite
        ]
    );
    assert_eq!(last_error(), "q[0]: must be finite, got NaN");
    unsafe {
        tddob_controller_free(direct);
        tddob_estimator_free(e);
    }
}
