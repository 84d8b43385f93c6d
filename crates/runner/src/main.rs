//! `tddob`: robot-arm disturbance experiments from the command line.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use tddob::paper::{self, PaperOptions};
use tddob::recording::Viewer;
use tddob::{check, compare, inspect, run_scene, scene, sweep, Error, RunOptions, StopToken};

#[derive(Parser)]
#[command(
    name = "tddob",
    version,
    about = "Disturbance-observer experiments: scenes in, CSV, metrics and Rerun recordings out"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scene and write trajectory.csv, metrics.json and recording.rrd.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output folder [default: out/<scene name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene value, e.g. --set controller.kp=50 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Also stream to a newly started Rerun viewer (bound to 127.0.0.1).
        #[arg(long, conflicts_with = "connect")]
        spawn: bool,
        /// Also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
        #[arg(long, value_name = "URL")]
        connect: Option<String>,
        /// Do not write recording.rrd.
        #[arg(long, conflicts_with_all = ["spawn", "connect"])]
        no_recording: bool,
    },
    /// Regression run: every scene headless and in parallel, metrics against stored baselines.
    Check {
        /// Scene files or folders [default: scenes].
        scenes: Vec<PathBuf>,
        /// Baseline folder.
        #[arg(long, default_value = "tests/baselines")]
        baselines: PathBuf,
        /// Parallel runs [default: the number of cores].
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
        /// Rewrite the baselines from this run (keeping their tolerances).
        #[arg(long)]
        bless: bool,
        /// Also write JUnit XML here.
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
        /// Output folder of the runs.
        #[arg(long, default_value = "out/check")]
        out: PathBuf,
    },
    /// Run a scene over a grid of overrides, in parallel; one summary row per run.
    Sweep {
        /// Scene file (TOML).
        scene: PathBuf,
        /// An axis of the grid, e.g. --grid controller.nominal_scale=0.5,1,1.9 (repeatable).
        #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true)]
        grid: Vec<String>,
        /// Override a scene value in every run (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Parallel runs [default: the number of cores].
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
        /// Run only the grid points with index % n == i (0-based), e.g. --shard 0/4.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Output folder: summary.csv, summary.json and one folder per run.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
    },
    /// Join the summaries of sweep shards into one.
    Merge {
        /// Output folder of the merged summary.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Shard output folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// Run one scene under several controllers and print their metrics side by side.
    Compare {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Controller variants, comma-separated (pd, pd-gravity, computed-torque,
        /// inverse-model, td-ideal, td-delayed, td-direct, td-high-gain).
        #[arg(long, value_delimiter = ',', required = true)]
        controllers: Vec<String>,
        /// Output folder; one subfolder per controller [default: out/<scene>-compare].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Do not write recording.rrd files.
        #[arg(long)]
        no_recording: bool,
    },
    /// Print the robot model as the simulator sees it: joints, links, M(q), g(q), free q̈.
    Inspect {
        /// URDF file.
        urdf: PathBuf,
        /// Folder searched for package:// URIs (repeatable).
        #[arg(long = "package-path", value_name = "DIR")]
        package_paths: Vec<PathBuf>,
        /// Hold a joint fixed, e.g. --lock panda_finger_joint1=0.02 (repeatable).
        #[arg(long = "lock", value_name = "JOINT=VALUE")]
        locked: Vec<String>,
        /// Configuration, comma-separated, in DOF order [default: zeros].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        q: Vec<f64>,
        /// Velocities for the Coriolis torque, comma-separated, in DOF order [default: zeros].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qd: Vec<f64>,
        /// Print JSON (keys: joints, links, mass_matrix, gravity_torque, free_acceleration, ...).
        #[arg(long)]
        json: bool,
        /// Which link inertias are repaired: off, degenerate or all (as plant.inertia_repair).
        #[arg(long, default_value = "degenerate", value_parser = repair_policy)]
        inertia_repair: tddob_model::InertiaRepair,
        /// Relative floor of the principal moments (as plant.inertia_floor).
        #[arg(long, default_value_t = tddob_model::inertia::DEFAULT_INERTIA_FLOOR)]
        inertia_floor: f64,
    },
    /// Predict a scene's closed loop from the paper's analysis: poles, stable m̂ interval,
    /// frequency responses (linear plants), modes of M⁻¹M̂ (arms).
    Analyze {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Override a scene value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Print JSON (keys: stable, spectral_radius, nominal_scale_range, frequency_response,
        /// configurations, ...).
        #[arg(long)]
        json: bool,
        /// Also write report.json and the figures (SVG and PNG) into this folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Configurations sampled along an arm's reference (besides q0 and the payloads).
        #[arg(long, default_value_t = 20)]
        samples: usize,
    },
    /// Static figures (SVG or PNG) of a run, comparison or sweep folder.
    Plot {
        /// A folder written by run, compare or sweep.
        dir: PathBuf,
        /// Output file, .svg or .png [default: DIR/plot.svg and DIR/plot.png].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Joints to draw, comma-separated [default: all up to three, else the three with the
        /// largest RMS error].
        #[arg(long, value_delimiter = ',')]
        joints: Vec<String>,
        /// Time window START,END in s [default: the whole run].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        window: Vec<f64>,
        /// A sweep: draw this metric (a key of summary.json's run metrics, or a unique dotted
        /// suffix of one, e.g. settled.sensor_noise.torque_rms) or grid axis on x; with --y.
        #[arg(long, requires = "y")]
        x: Option<String>,
        /// A sweep: the metric or axis on y; with --x.
        #[arg(long, requires = "x")]
        y: Option<String>,
        /// A sweep with --x/--y: the grid axis each curve runs along [default: the last axis].
        #[arg(long, requires = "x")]
        along: Option<String>,
    },
    /// The paper's Section 3: every plant scene under every DOB variant, as a table, and the
    /// four-plant figure (OUT/figure.svg, OUT/figure.png).
    Paper {
        /// Folder of the plant scenes.
        #[arg(long, default_value = "scenes/paper")]
        scenes: PathBuf,
        /// Output folder; one subfolder per plant and variant.
        #[arg(long, default_value = "out/paper")]
        out: PathBuf,
        /// Bandwidth of the low-pass Q of the `+Q` variants, rad/s.
        #[arg(long, default_value_t = 40.0)]
        q_bandwidth: f64,
        /// Do not write recording.rrd files.
        #[arg(long)]
        no_recording: bool,
    },
}

/// `--inertia-repair`, spelled as `plant.inertia_repair` is in a scene.
fn repair_policy(value: &str) -> Result<tddob_model::InertiaRepair, String> {
    serde::Deserialize::deserialize(
        serde::de::value::StrDeserializer::<serde::de::value::Error>::new(value),
    )
    .map_err(|_| format!("`{value}`: expected off, degenerate or all"))
}

/// `-j N`, or the number of cores; never more than the machine runs at once (a warning says
/// so): `-j 1000000` must not start a million threads.
fn jobs_or_cores(jobs: Option<usize>) -> Result<usize, Error> {
    let cores = tddob::max_jobs();
    match jobs {
        Some(0) => Err(Error::Usage("-j: must be at least 1".into())),
        Some(n) if n > cores => {
            warn(&format!(
                "-j {n}: more than the machine's {cores} parallel threads; running {cores} at a time"
            ));
            Ok(cores)
        }
        Some(n) => Ok(n),
        None => Ok(cores),
    }
}

/// A line on stderr; a stderr that cannot be written loses it, never the run.
fn err_line(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

/// A warning on stderr, on one line.
fn warn(message: &str) {
    err_line(&format!("warning: {}", tddob::one_line(message)));
}

/// Writes `text` to stdout; a failed write (a full disk, a closed pipe) is an I/O error
/// naming stdout, never a panic.
fn out_text(text: &str) -> Result<(), Error> {
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .map_err(|e| Error::io("stdout", format!("cannot write: {e}")))
}

/// What a command ended with, when it did not fail.
enum Done {
    Ok,
    /// `check` found regressions: exit code 1.
    Regressions,
}

fn run(cli: Cli, stop: &StopToken) -> Result<Done, Error> {
    // These never look at the interrupt: a signal ends them at once.
    if matches!(
        cli.command,
        Command::Inspect { .. } | Command::Plot { .. } | Command::Merge { .. }
    ) {
        tddob::signal::exit_at_once();
    }
    match cli.command {
        Command::Check {
            scenes,
            baselines,
            jobs,
            bless,
            junit,
            out,
        } => {
            let jobs = jobs_or_cores(jobs)?;
            if let Some(path) = &junit {
                check::junit_writable(path)?;
            }
            let scenes = if scenes.is_empty() {
                vec![PathBuf::from("scenes")]
            } else {
                scenes
            };
            let (outcomes, interrupted) = check::run(&check::CheckOptions {
                scenes,
                baselines,
                jobs,
                bless,
                out,
                stop: stop.clone(),
            })?;
            out_text(&check::table(&outcomes))?;
            if let Some(path) = junit {
                check::write_junit(&path, &outcomes)?;
            }
            let failed = outcomes.iter().filter(|o| o.is_failure()).count();
            out_text(&format!(
                "{} passed, {failed} failed\n",
                outcomes.len() - failed
            ))?;
            if let Some(e) = interrupted {
                return Err(e);
            }
            if let Some(bad) = outcomes.iter().find(|o| o.is_bad_input()) {
                if let check::Status::Failed(message) = &bad.status {
                    return Err(Error::Usage(message.clone()));
                }
            }
            Ok(if failed > 0 {
                Done::Regressions
            } else {
                Done::Ok
            })
        }
        Command::Run {
            scene: path,
            out,
            overrides,
            spawn,
            connect,
            no_recording,
        } => {
            let out = match out {
                Some(out) => out,
                None => PathBuf::from("out").join(scene::load(&path, &overrides)?.name()),
            };
            let viewer = match (spawn, connect) {
                (true, _) => Viewer::Spawn,
                (false, Some(url)) => Viewer::Connect(url),
                (false, None) => Viewer::None,
            };
            let report = run_scene(
                &path,
                &RunOptions {
                    overrides,
                    out,
                    recording: !no_recording,
                    viewer,
                    stop: stop.clone(),
                },
            )?;
            for w in &report.metrics.warnings {
                warn(w);
            }
            let figure = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"));
            let mut text = String::new();
            for (joint, m) in &report.metrics.joints {
                text.push_str(&format!(
                    "{joint}: rms|e| {}, steady-state e {}, peak |tau| {:.3e}\n",
                    figure(m.windows.get("all").and_then(|w| w.rms_error)),
                    figure(m.steady_state_error),
                    m.peak_torque
                ));
            }
            text.push_str(&format!(
                "wrote {}\n",
                tddob::one_line(&report.out.display().to_string())
            ));
            out_text(&text)?;
            Ok(Done::Ok)
        }
        Command::Sweep {
            scene: path,
            grid,
            overrides,
            jobs,
            shard,
            out,
        } => {
            let grid = grid
                .iter()
                .map(|g| sweep::parse_axis(g))
                .collect::<Result<Vec<_>, _>>()?;
            sweep::check_grid(&grid)?;
            let shard = shard.as_deref().map(sweep::parse_shard).transpose()?;
            let jobs = jobs_or_cores(jobs)?;
            let rows = sweep::run(&sweep::SweepOptions {
                scene: path,
                grid,
                overrides,
                jobs,
                shard,
                out: out.clone(),
                stop: stop.clone(),
            })?;
            out_text(&format!(
                "{}wrote {}\n",
                sweep::report(&rows),
                tddob::one_line(&out.join(tddob::output::SUMMARY_CSV).display().to_string())
            ))?;
            Ok(Done::Ok)
        }
        Command::Merge { out, shards } => {
            let rows = sweep::merge(&shards, &out)?;
            out_text(&sweep::report(&rows))?;
            Ok(Done::Ok)
        }
        Command::Compare {
            scene: path,
            controllers,
            out,
            overrides,
            no_recording,
        } => {
            let out = match out {
                Some(out) => out,
                None => compare::default_out(&scene::load(&path, &overrides)?.name()),
            };
            let entries = compare::run(&path, &controllers, &overrides, &out, !no_recording, stop)?;
            out_text(&compare::table(&entries))?;
            Ok(Done::Ok)
        }
        Command::Inspect {
            urdf,
            package_paths,
            locked,
            q,
            qd,
            json,
            inertia_repair,
            inertia_floor,
        } => {
            if !(inertia_floor > 0.0 && inertia_floor < 1.0) {
                return Err(Error::Usage(format!(
                    "--inertia-floor {inertia_floor}: must be > 0 and < 1"
                )));
            }
            let inertia = tddob_model::InertiaPolicy {
                repair: inertia_repair,
                floor: inertia_floor,
            };
            let report = inspect::inspect(&urdf, &package_paths, &locked, &q, &qd, inertia)?;
            if json {
                out_text(&format!(
                    "{}\n",
                    serde_json::to_string_pretty(&report).expect("report serialises")
                ))?;
            } else {
                out_text(&inspect::text(&report))?;
            }
            Ok(Done::Ok)
        }
        Command::Analyze {
            scene: path,
            overrides,
            json,
            out,
            samples,
        } => {
            if samples > 1000 {
                return Err(Error::Usage(format!(
                    "--samples {samples}: at most 1000 configurations"
                )));
            }
            let scene = scene::load(&path, &overrides)?;
            let (experiment, _plant) = tddob::experiment::build(&scene)?;
            let report = tddob::analyze::interruptible(&experiment, samples.max(1), stop).ok_or(
                Error::InterruptedEarly {
                    scene: path.clone(),
                },
            )?;
            let text = serde_json::to_string_pretty(&report).expect("report serialises");
            if let Some(dir) = out {
                let staged = tddob::output::Staged::new(&dir)?;
                let file = staged.path().join(tddob::output::REPORT);
                std::fs::write(&file, format!("{text}\n"))
                    .map_err(|e| Error::io(&file, e))
                    .and_then(|()| tddob::analyze::figures(&report, staged.path()).map(|_| ()))
                    .map_err(|e| staged.unstage(e))?;
                staged.commit()?;
            }
            if json {
                out_text(&format!("{text}\n"))?;
            } else {
                out_text(&tddob::analyze::text(&report))?;
            }
            Ok(Done::Ok)
        }
        Command::Plot {
            dir,
            out,
            joints,
            window,
            x,
            y,
            along,
        } => {
            let options = tddob::plot::PlotOptions {
                relation: x.zip(y).map(|(x, y)| tddob::plot::Relation { x, y, along }),
                joints,
                window: match window.as_slice() {
                    [] => None,
                    [a, b] => Some((*a, *b)),
                    _ => return Err(Error::Usage("--window: give START,END".into())),
                },
                out,
            };
            for file in tddob::plot::plot(&dir, &options)? {
                err_line(&format!(
                    "wrote {}",
                    tddob::one_line(&file.display().to_string())
                ));
            }
            Ok(Done::Ok)
        }
        Command::Paper {
            scenes,
            out,
            q_bandwidth,
            no_recording,
        } => {
            let rows = paper::run(&PaperOptions {
                scenes,
                out: out.clone(),
                q_bandwidth,
                recording: !no_recording,
                stop: stop.clone(),
            })?;
            out_text(&paper::table(&rows))?;
            for file in tddob::plot::paper_figure(&out, &rows)? {
                err_line(&format!(
                    "wrote {}",
                    tddob::one_line(&file.display().to_string())
                ));
            }
            Ok(Done::Ok)
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Ctrl-C and SIGTERM end the run at the next sample; the outputs are then flushed as at
    // the end.
    let stop = StopToken::new();
    if let Err(e) = tddob::signal::install(&stop) {
        warn(&format!(
            "no signal handler ({e}); an interrupt will lose unflushed output"
        ));
    }
    // A panic is a bug, but the user still gets one line and exit code 2, never a backtrace
    // dump; the default hook would print "panicked at" first.
    std::panic::set_hook(Box::new(|_| {}));
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(cli, &stop))) {
        Ok(Ok(Done::Ok)) => ExitCode::SUCCESS,
        Ok(Ok(Done::Regressions)) => ExitCode::from(1),
        Ok(Err(e)) => {
            let interrupted = matches!(
                e,
                Error::Interrupted { .. }
                    | Error::InterruptedEarly { .. }
                    | Error::InterruptedSweep { .. }
            );
            let code = if interrupted {
                tddob::signal::exit_code()
            } else {
                e.exit_code()
            };
            let by = match tddob::signal::last() {
                Some(tddob::signal::SIGTERM) if interrupted => " (SIGTERM)",
                _ => "",
            };
            err_line(&format!("error: {}{by}", tddob::one_line(&e.to_string())));
            ExitCode::from(code)
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown cause".into());
            err_line(&format!(
                "error: internal error ({}); the input reached a case tddob does not check yet: please report it with the scene",
                tddob::one_line(&what)
            ));
            ExitCode::from(2)
        }
    }
}
