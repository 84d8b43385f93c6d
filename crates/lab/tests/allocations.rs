//! `step()` allocates nothing once a run is under way, on every shipped scene (payloads
//! attached and detached, sensors with an estimator, the linear paper plants, contact and
//! collision detection), both with no outputs and with every output a recording asks for.
//!
//! The one exception is Rapier's and parry's own, near an obstacle: a pair of shapes whose
//! bounding boxes meet gets contact manifolds, island links and solver rows, and continuous
//! collision detection sweeps fast links into new lists. Those steps are bounded instead.
//!
//! A counting global allocator counts the calling thread's allocations, so that tests running
//! in parallel do not disturb each other. Nothing of a step runs on another thread: the plant
//! is stepped on the caller's thread (Rapier is built without its `parallel` feature).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

use tddob_lab::{scene, step, Outputs, RunState};
use tddob_sim::Plant;

/// Steps after which a run allocates nothing: the first steps size Rapier's island, contact
/// and solver buffers and the joints' delay lines. A run's later steps that allocate are what
/// this test finds.
const WARM_UP: usize = 10;

/// The most a step near an obstacle may allocate. Measured: 16 at the press's first contact
/// (four box–box manifolds, the island merge, the solver's contact rows), 11 at the collision
/// scene's first touch; a step allocates once per new object, never per sample.
const NEAR_CONTACT_BOUND: u64 = 64;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the allocator also runs while the thread's locals are torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is passed on to `System` unchanged; only a counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Every scene the project ships (`scenes/**/*.toml`).
fn shipped_scenes() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("scenes folder") {
            let path = entry.expect("folder entry").path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "toml") {
                out.push(path);
            }
        }
    }
    let mut scenes = Vec::new();
    walk(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes"),
        &mut scenes,
    );
    scenes.sort();
    scenes
}

/// What the steps of a run after [`WARM_UP`] allocated.
struct Allocations {
    /// `(step, allocations)` of each step that allocated with no contact pair before or after.
    away_from_obstacles: Vec<(usize, u64)>,
    /// Steps with no contact pair before or after.
    steps_away: usize,
    /// Steps with a contact pair before or after, and the most one of them allocated.
    steps_near: usize,
    most_near: u64,
    /// Steps run, and planned.
    steps: usize,
    planned: usize,
}

/// The contact pairs the plant's narrow phase tracks (none for a plant without shapes).
fn contact_pairs(plant: &dyn Plant) -> usize {
    plant.arm().map_or(0, |arm| arm.contact_pair_count())
}

/// Runs `scene` to its end with `outputs` asked of every step, calling `inside` within each
/// step's count.
fn allocations_of(scene: &Path, outputs: Outputs, mut inside: impl FnMut()) -> Allocations {
    let loaded = scene::load(scene, &[]).expect("a shipped scene loads");
    let (experiment, mut plant) = tddob_lab::build(&loaded).expect("a shipped scene builds");
    let mut state = RunState::new(&experiment, plant.as_ref());
    state.outputs = outputs;
    let mut found = Allocations {
        away_from_obstacles: Vec::with_capacity(experiment.steps),
        steps_away: 0,
        steps_near: 0,
        most_near: 0,
        steps: 0,
        planned: experiment.steps,
    };
    while !state.finished(&experiment) {
        let k = state.k;
        let pairs_before = contact_pairs(plant.as_ref());
        let before = allocations();
        step(&experiment, &mut state, plant.as_mut());
        inside();
        let used = allocations() - before;
        let near = pairs_before > 0 || contact_pairs(plant.as_ref()) > 0;
        if k < WARM_UP {
            continue;
        }
        if near {
            found.steps_near += 1;
            found.most_near = found.most_near.max(used);
        } else {
            found.steps_away += 1;
            if used > 0 {
                found.away_from_obstacles.push((k, used));
            }
        }
    }
    found.steps = state.k;
    found
}

#[test]
fn no_step_of_a_shipped_scene_allocates_after_the_first_few() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 16, "the shipped scenes: {scenes:?}");
    let mut failures = Vec::new();
    for scene in &scenes {
        let name = scene
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        for outputs in [Outputs::default(), Outputs::ALL] {
            let found = allocations_of(scene, outputs, || ());
            assert_eq!(found.steps, found.planned, "{name} ends early");
            // The scenes without an obstacle are away from one all along; the contact scenes
            // are near one for part of the run (the collision scene's obstacle is within the
            // arm's bounding boxes from the start): both halves of the test are exercised.
            let contact_scene = name.contains("press") || name.contains("collision");
            assert_eq!(
                found.steps_near > 0,
                contact_scene,
                "{name}: {} near",
                found.steps_near
            );
            if !contact_scene {
                assert_eq!(found.steps_away, found.steps - WARM_UP, "{name}");
            }
            if !found.away_from_obstacles.is_empty() || found.most_near > NEAR_CONTACT_BOUND {
                let first = &found.away_from_obstacles[..found.away_from_obstacles.len().min(4)];
                failures.push(format!(
                    "{name} ({outputs:?}): {} of {} steps away from obstacles allocate, first {first:?}; \
                     at most {} in a step near one",
                    found.away_from_obstacles.len(),
                    found.steps_away,
                    found.most_near,
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The counter sees what a step would allocate: one `Vec` per step inside the measured
/// window is found in every step after the warm-up.
#[test]
fn one_vec_per_step_is_found_in_every_step() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/planar-paper.toml");
    let found = allocations_of(&scene, Outputs::default(), || {
        drop(std::hint::black_box(vec![0.0_f64; 7]));
    });
    assert_eq!(found.away_from_obstacles.len(), found.steps - WARM_UP);
    let counts = &found.away_from_obstacles;
    assert!(counts.iter().all(|&(_, n)| n == 1), "{:?}", &counts[..4]);
}
