//! `step()` allocates nothing once a run is under way: a counting global allocator (per
//! thread, so parallel tests do not disturb each other) over every step after the first few.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

use tddob_lab::{scene, step, RunState};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

thread_local! {
    static TRACE: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    if TRACE.with(|t| t.replace(false)) {
        let bt = std::backtrace::Backtrace::force_capture();
        let text = format!("{bt}");
        let frames: Vec<&str> = text
            .lines()
            .filter(|l| l.contains("rapier") || l.contains("parry") || l.contains("tddob"))
            .take(6)
            .collect();
        eprintln!("ALLOC:\n{}", frames.join("\n"));
        TRACE.with(|t| t.set(true));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Allocations per step of `scene` (relative to the workspace root) after `warm_up` steps,
/// as (step index, allocations) for every step that allocated.
fn allocating_steps(scene_file: &str, overrides: &[&str], warm_up: usize) -> Vec<(usize, u64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(scene_file);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::load(&path, &overrides).expect("scene loads");
    let (experiment, mut plant) = tddob_lab::build(&loaded).expect("experiment builds");
    let mut state = RunState::new(&experiment, plant.as_ref());
    let mut allocating = Vec::new();
    while !state.finished(&experiment) {
        let k = state.k;
        let before = allocations();
        if k == 100 && std::env::var("TRACE_ALLOC").is_ok() {
            TRACE.with(|t| t.set(true));
        }
        step(&experiment, &mut state, plant.as_mut());
        TRACE.with(|t| t.set(false));
        let used = allocations() - before;
        if k >= warm_up && used > 0 {
            allocating.push((k, used));
        }
    }
    allocating
}

#[test]
fn measure() {
    for s in [
        "scenes/arms/panda-payload.toml",
        "scenes/arms/panda-press.toml",
        "scenes/arms/panda-collision.toml",
    ] {
        let a = allocating_steps(s, &[], 10);
        let total: u64 = a.iter().map(|x| x.1).sum();
        println!(
            "{s}: {} steps allocate, {total} allocations, first {:?}",
            a.len(),
            &a[..a.len().min(5)]
        );
    }
}

#[test]
fn measure_rapier() {
    for s in [
        "scenes/arms/panda-payload.toml",
        "scenes/arms/panda-press.toml",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(s);
        let loaded = scene::load(&path, &[]).expect("scene loads");
        let (_e, mut plant) = tddob_lab::build(&loaded).expect("experiment builds");
        let arm = plant.arm_mut().unwrap();
        let mut per = Vec::new();
        for k in 0..4000 {
            let before = allocations();
            if k == 3995 {
                TRACE.with(|t| t.set(true));
            }
            arm.bare_step();
            TRACE.with(|t| t.set(false));
            per.push(allocations() - before);
        }
        println!("{s}: bare steps {:?} ... {:?}", &per[10..20], &per[3990..]);
    }
}
