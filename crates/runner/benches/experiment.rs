//! The whole experiment loop on the Panda free-space TD-DOB scene (dt = T = 1 ms, 5 s), against
//! bare Rapier stepping, with the CSV, and with full-rate Rerun logging; and the one-off cost of
//! a recording (blueprint and the Panda's 10 MB of meshes, flush and footer).
//! Also exactly the default command (`tddob run`) on the Panda scenes, with and without the
//! recording, and an 8-run sweep on one and two threads.
//! Run: `cargo bench -p tddob --bench experiment`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use tddob::experiment::{self, RowSink};
use tddob::metrics::MetricsSink;
use tddob::recording::{RerunSink, Viewer};
use tddob::scene;
use tddob::trajectory::CsvSink;

const STEPS: usize = 5000;

fn scene_file() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/panda-payload.toml")
}

fn loaded() -> scene::LoadedScene {
    // Free space: no payload; 5 s of simulated time.
    scene::load(&scene_file(), &["payload=[]".into(), "duration=5".into()]).expect("scene")
}

fn loops(c: &mut Criterion) {
    let mut group = c.benchmark_group("panda_5000_steps");
    group.sample_size(10);
    let scene = loaded();
    group.bench_function("bare_rapier", |b| {
        b.iter_with_setup(
            || experiment::build(&scene).expect("build").1,
            |mut plant| {
                // The same arm, stepped by Rapier alone.
                let arm = plant.arm_mut().expect("arm");
                for _ in 0..STEPS {
                    arm.bare_step();
                }
                plant
            },
        )
    });
    group.bench_function("experiment_loop", |b| {
        b.iter_with_setup(
            || experiment::build(&scene).expect("build"),
            |(experiment, mut plant)| {
                let mut metrics = MetricsSink::new();
                experiment::run(
                    &experiment,
                    plant.as_mut(),
                    &mut [&mut metrics as &mut dyn RowSink<tddob::Error>],
                )
                .expect("run");
            },
        )
    });
    let dir = std::env::temp_dir().join("tddob-bench");
    std::fs::create_dir_all(&dir).expect("temp dir");
    group.bench_function("experiment_loop_with_csv", |b| {
        b.iter_with_setup(
            || experiment::build(&scene).expect("build"),
            |(experiment, mut plant)| {
                let mut metrics = MetricsSink::new();
                let mut csv =
                    CsvSink::create(&dir.join("bench.csv"), &experiment.joints).expect("csv");
                experiment::run(
                    &experiment,
                    plant.as_mut(),
                    &mut [&mut metrics as &mut dyn RowSink<tddob::Error>, &mut csv],
                )
                .expect("run");
                csv.finish().expect("flush");
            },
        )
    });
    group.bench_function("recording_setup_and_flush_only", |b| {
        b.iter_with_setup(
            || experiment::build(&scene).expect("build"),
            |(experiment, plant)| {
                let rerun = RerunSink::create(
                    &dir.join("setup.rrd"),
                    "bench",
                    plant.arm(),
                    &Viewer::None,
                    &tddob::recording::Layout::of(&experiment),
                )
                .expect("recording");
                rerun.finish().expect("flush");
            },
        )
    });
    group.bench_function("experiment_loop_with_rerun", |b| {
        b.iter_with_setup(
            || experiment::build(&scene).expect("build"),
            |(experiment, mut plant)| {
                let mut metrics = MetricsSink::new();
                let mut rerun = RerunSink::create(
                    &dir.join("bench.rrd"),
                    "bench",
                    plant.arm(),
                    &Viewer::None,
                    &tddob::recording::Layout::of(&experiment),
                )
                .expect("recording");
                experiment::run(
                    &experiment,
                    plant.as_mut(),
                    &mut [&mut metrics as &mut dyn RowSink<tddob::Error>, &mut rerun],
                )
                .expect("run");
                rerun.finish().expect("flush");
            },
        )
    });
    group.finish();
}

/// Exactly the default command's work, `tddob run SCENE` (load, check, build, run, write the
/// CSV, metrics and optionally the recording, staged and renamed into place), on the shipped
/// scenes; and a sweep of 8 Panda runs on one and on two threads.
fn default_command(c: &mut Criterion) {
    let mut group = c.benchmark_group("tddob_run");
    group.sample_size(10);
    let out = std::env::temp_dir().join("tddob-bench-run");
    for name in ["panda-payload", "panda-press"] {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/arms/{name}.toml"));
        for recording in [false, true] {
            let options = tddob::RunOptions {
                overrides: Vec::new(),
                out: out.join(name),
                recording,
                viewer: Viewer::None,
            };
            let label = if recording {
                "with_recording"
            } else {
                "csv_and_metrics"
            };
            group.bench_function(format!("{name}/{label}"), |b| {
                b.iter(|| tddob::run_scene(&path, &options).expect("run"))
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("sweep_8_panda_runs");
    group.sample_size(10);
    for jobs in [1, 2] {
        let options = tddob::sweep::SweepOptions {
            scene: scene_file(),
            grid: vec![
                tddob::sweep::parse_axis("controller.kp=390,392,394,396,398,400,402,404")
                    .expect("axis"),
            ],
            overrides: Vec::new(),
            jobs,
            shard: None,
            out: out.join(format!("sweep{jobs}")),
        };
        group.bench_function(format!("jobs_{jobs}"), |b| {
            b.iter(|| tddob::sweep::run(&options).expect("sweep"))
        });
    }
    group.finish();
}

criterion_group!(benches, loops, default_command);
criterion_main!(benches);
