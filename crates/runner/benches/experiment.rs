//! What a control step costs, against its parts, on the Panda scenes: Rapier's own step
//! (timed inside the run, as MuJoCo's `mjData.timer` times its stages), the lab's `step()`
//! with no sink, with the CSV and metrics sinks of the default command, and the whole
//! `tddob run` process; then the recording, and a sweep on one and two threads.
//!
//! Run: `cargo bench -p tddob --bench experiment --profile dev` (the profile `cargo run`
//! builds; `--profile dev` avoids a second, release build of every dependency). Every figure
//! is the median of the repetitions, the variants interleaved so that a slower spell of the
//! machine falls on all of them; the range is beside it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use tddob::experiment::{self, NoiseTwin, RowSink};
use tddob::metrics::MetricsSink;
use tddob::recording::{Layout, RerunSink, Viewer};
use tddob::scene;
use tddob::trajectory::CsvSink;

/// Repetitions of every measurement.
const REPEAT: usize = 5;

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/arms/{name}.toml"))
}

/// Seconds per control step of each repetition.
#[derive(Default)]
struct Samples(Vec<f64>);

impl Samples {
    fn push(&mut self, total: Duration, steps: usize) {
        self.0.push(total.as_secs_f64() / steps as f64);
    }

    fn median(&self) -> f64 {
        let mut v = self.0.clone();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    /// `median (min–max)` in µs.
    fn micros(&self) -> String {
        let (lo, hi) = self.0.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
        format!(
            "{:.2} µs ({:.2}–{:.2})",
            self.median() * 1e6,
            lo * 1e6,
            hi * 1e6
        )
    }
}

/// The run's steps with `sinks`, and the time inside Rapier's step among them.
fn lab_run(
    loaded: &scene::LoadedScene,
    sinks: &mut [&mut dyn RowSink<tddob::Error>],
) -> (Duration, Duration) {
    let (e, mut plant) = experiment::build(loaded).expect("build");
    let start = Instant::now();
    experiment::run(&e, plant.as_mut(), None, sinks, &Default::default()).expect("run");
    let total = start.elapsed();
    let rapier = plant.arm().expect("an arm").physics_time();
    (total, rapier)
}

/// The run with the default command's sinks: the CSV (on its writer thread) and the metrics.
fn lab_run_with_outputs(loaded: &scene::LoadedScene, dir: &Path) -> Duration {
    let (e, mut plant) = experiment::build(loaded).expect("build");
    let twin = NoiseTwin::of(loaded).expect("twin");
    assert!(twin.is_none(), "the benchmark scenes have no noise twin");
    let start = Instant::now();
    let mut metrics = MetricsSink::new(&e, false);
    let mut csv = CsvSink::create(&dir.join("bench.csv"), &e.joints).expect("csv");
    experiment::run(
        &e,
        plant.as_mut(),
        None,
        &mut [&mut metrics, &mut csv],
        &Default::default(),
    )
    .expect("run");
    csv.finish().expect("flush");
    start.elapsed()
}

/// `tddob run SCENE --no-recording`, the whole process.
fn process(scene: &Path, out: &Path) -> Duration {
    let start = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .arg("run")
        .arg(scene)
        .args(["--no-recording", "--out"])
        .arg(out)
        .output()
        .expect("tddob starts");
    let elapsed = start.elapsed();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    elapsed
}

/// The per-step table of one scene.
fn control_step(name: &str, dir: &Path) {
    let path = scene_path(name);
    let loaded = scene::load(&path, &[]).expect("scene");
    let steps = experiment::build(&loaded).expect("build").0.steps;
    let (mut rapier, mut bare, mut outputs, mut whole) = (
        Samples::default(),
        Samples::default(),
        Samples::default(),
        Samples::default(),
    );
    for _ in 0..REPEAT {
        let (total, in_rapier) = lab_run(&loaded, &mut []);
        bare.push(total, steps);
        rapier.push(in_rapier, steps);
        outputs.push(lab_run_with_outputs(&loaded, dir), steps);
        whole.push(process(&path, &dir.join(name)), steps);
    }
    let share = (bare.median() - rapier.median()) / rapier.median();
    println!(
        "| {name} ({steps} steps) | Rapier's step (inside the run) | {} |",
        rapier.micros()
    );
    println!("| | `step()`, no sink | {} |", bare.micros());
    println!(
        "| | the lab's own work (`step()` − Rapier) | {:.2} µs, {:.1} % of Rapier's step |",
        (bare.median() - rapier.median()) * 1e6,
        share * 100.0
    );
    println!("| | `step()` + CSV + metrics | {} |", outputs.micros());
    println!(
        "| | `tddob run --no-recording`, whole process | {} |",
        whole.micros()
    );
}

/// The recording's cost: a run with it beside the same run without.
fn recording(dir: &Path) {
    let loaded = scene::load(&scene_path("panda-payload"), &[]).expect("scene");
    let steps = experiment::build(&loaded).expect("build").0.steps;
    let mut with = Samples::default();
    for _ in 0..REPEAT {
        let (e, mut plant) = experiment::build(&loaded).expect("build");
        let start = Instant::now();
        let mut metrics = MetricsSink::new(&e, false);
        let mut rerun = RerunSink::create(
            &dir.join("bench.rrd"),
            "bench",
            plant.arm(),
            &Viewer::None,
            &Layout::of(&e),
        )
        .expect("recording");
        experiment::run(
            &e,
            plant.as_mut(),
            None,
            &mut [&mut metrics, &mut rerun],
            &Default::default(),
        )
        .expect("run");
        rerun.finish().expect("flush");
        with.push(start.elapsed(), steps);
    }
    println!(
        "| panda-payload | `step()` + metrics + full-rate recording (blueprint, meshes, flush) | {} |",
        with.micros()
    );
}

/// A sweep of 8 Panda runs on one and on two threads: runs per second.
fn sweep(dir: &Path) {
    for jobs in [1, 2] {
        let options = tddob::sweep::SweepOptions {
            scene: scene_path("panda-payload"),
            grid: vec![
                tddob::sweep::parse_axis("controller.kp=390,392,394,396,398,400,402,404")
                    .expect("axis"),
            ],
            overrides: Vec::new(),
            jobs,
            shard: None,
            out: dir.join(format!("sweep{jobs}")),
            stop: Default::default(),
        };
        let mut times = Vec::new();
        for _ in 0..3 {
            let start = Instant::now();
            tddob::sweep::run(&options).expect("sweep");
            times.push(start.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| sweep of 8 panda-payload runs | -j {jobs} | {:.3} s, {:.2} runs/s |",
            times[1],
            8.0 / times[1]
        );
    }
}

/// `--steps-only`: one run of each scene's steps and nothing else, for an instruction count
/// (`.ci/speed-guard` runs it under callgrind and compares `step()` with Rapier's step).
fn steps_only() {
    for name in ["panda-payload", "panda-press"] {
        let loaded = scene::load(&scene_path(name), &[]).expect("scene");
        lab_run(&loaded, &mut []);
    }
}

fn main() {
    if std::env::args().any(|a| a == "--steps-only") {
        return steps_only();
    }
    // `cargo bench` passes `--bench`; a filter is not supported (everything runs, ~1 min).
    let dir = std::env::temp_dir().join(format!("tddob-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    println!("| scene | what | per control step |");
    println!("|---|---|---:|");
    control_step("panda-payload", &dir);
    control_step("panda-press", &dir);
    recording(&dir);
    sweep(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}
