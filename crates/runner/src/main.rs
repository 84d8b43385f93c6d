//! `tddob`: robot-arm disturbance experiments from the command line. This file parses the
//! command line and dispatches; the commands, their argument checks and their errors are the
//! library's (`tddob`), which the Python module calls too.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use tddob::analyze::AnalyzeOptions;
use tddob::check::CheckOptions;
use tddob::inspect::InspectOptions;
use tddob::paper::PaperOptions;
use tddob::plot::{PlotOptions, Relation};
use tddob::recording::Viewer;
use tddob::sweep::SweepOptions;
use tddob::{cli, one_line, Error, RunOptions, StopToken};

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
    Run(RunArgs),
    /// Regression run: every scene headless and in parallel, metrics against stored baselines.
    Check(CheckArgs),
    /// Run a scene over a grid of overrides, in parallel; one summary row per run.
    Sweep(SweepArgs),
    /// Join the summaries of sweep shards into one.
    Merge(MergeArgs),
    /// Run one scene under several controllers and print their metrics side by side.
    Compare(CompareArgs),
    /// Print the robot model as the simulator sees it: joints, links, M(q), g(q), free q̈.
    Inspect(InspectArgs),
    /// Predict a scene's closed loop from the paper's analysis: poles, stable m̂ interval,
    /// frequency responses (linear plants), modes of M⁻¹M̂ (arms).
    Analyze(AnalyzeArgs),
    /// Static figures (SVG or PNG) of a run, comparison or sweep folder.
    Plot(PlotArgs),
    /// The paper's Section 3: every plant scene under every DOB variant, as a table, and the
    /// four-plant figure (OUT/figure.svg, OUT/figure.png).
    Paper(PaperArgs),
}

#[derive(Args)]
struct RunArgs {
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
}

#[derive(Args)]
struct CheckArgs {
    /// Scene files or folders.
    #[arg(default_value = "scenes")]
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
}

#[derive(Args)]
struct SweepArgs {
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
}

#[derive(Args)]
struct MergeArgs {
    /// Output folder of the merged summary.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Shard output folders.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

#[derive(Args)]
struct CompareArgs {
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
}

#[derive(Args)]
struct InspectArgs {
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
    #[arg(long, default_value = "degenerate")]
    inertia_repair: String,
    /// Relative floor of the principal moments (as plant.inertia_floor).
    #[arg(long, default_value_t = tddob_model::inertia::DEFAULT_INERTIA_FLOOR)]
    inertia_floor: f64,
}

#[derive(Args)]
struct AnalyzeArgs {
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
}

#[derive(Args)]
struct PlotArgs {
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
}

#[derive(Args)]
struct PaperArgs {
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
}

/// A line on stderr; a stderr that cannot be written loses it, never the run.
fn err_line(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

/// A warning on stderr, on one line.
fn warn(message: &str) {
    err_line(&format!("warning: {}", one_line(message)));
}

/// Writes `text` to stdout; a failed write (a full disk) is an I/O error naming stdout, never
/// a panic. A reader that went away (`| head`, `| true`: a closed pipe) loses the text, not the
/// command: its files are written before it, and its exit code stays the documented one.
fn out_text(text: &str) -> Result<(), Error> {
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        done => done.map_err(|e| Error::output_io("stdout", Some("cannot write"), e)),
    }
}

/// Each file written, on stderr.
fn wrote(files: &[PathBuf]) {
    for file in files {
        err_line(&format!("wrote {}", one_line(&file.display().to_string())));
    }
}

/// `-j`'s runs at once; a warning when the machine runs fewer.
fn jobs(requested: Option<usize>) -> Result<usize, Error> {
    let jobs = tddob::jobs(requested)?;
    if let Some(n) = jobs.capped_from {
        warn(&format!(
            "-j {n}: more than the machine's {} parallel threads; running {} at a time",
            jobs.run, jobs.run
        ));
    }
    Ok(jobs.run)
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
        Command::Inspect(_) | Command::Plot(_) | Command::Merge(_)
    ) {
        tddob::signal::exit_at_once();
    }
    match cli.command {
        Command::Check(args) => return check(args, stop),
        Command::Run(args) => run_scene(args, stop),
        Command::Sweep(args) => sweep(args, stop),
        Command::Merge(args) => out_text(&tddob::sweep::report(&tddob::sweep::merge(
            &args.shards,
            &args.out,
        )?)),
        Command::Compare(args) => compare(args, stop),
        Command::Inspect(args) => inspect(args),
        Command::Analyze(args) => analyze(args, stop),
        Command::Plot(args) => plot(args),
        Command::Paper(args) => paper(args, stop),
    }
    .map(|()| Done::Ok)
}

fn run_scene(args: RunArgs, stop: &StopToken) -> Result<(), Error> {
    let out = match args.out {
        Some(out) => out,
        None => tddob::default_out(&args.scene, &args.overrides)?,
    };
    let viewer = match (args.spawn, args.connect) {
        (true, _) => Viewer::Spawn,
        (false, Some(url)) => Viewer::Connect(url),
        (false, None) => Viewer::None,
    };
    let options = RunOptions {
        overrides: args.overrides,
        out,
        recording: !args.no_recording,
        viewer,
        stop: stop.clone(),
    };
    let report = tddob::run_scene(&args.scene, &options)?;
    for w in &report.metrics.warnings {
        warn(w);
    }
    out_text(&report.text())
}

fn check(args: CheckArgs, stop: &StopToken) -> Result<Done, Error> {
    let options = CheckOptions {
        scenes: args.scenes,
        baselines: args.baselines,
        jobs: jobs(args.jobs)?,
        bless: args.bless,
        out: args.out,
        stop: stop.clone(),
    };
    let checked = tddob::check::check(&options, args.junit.as_deref())?;
    out_text(&checked.text())?;
    Ok(match checked.verdict()? {
        true => Done::Regressions,
        false => Done::Ok,
    })
}

fn sweep(args: SweepArgs, stop: &StopToken) -> Result<(), Error> {
    let options = SweepOptions {
        scene: args.scene,
        grid: tddob::sweep::axes(&args.grid)?,
        overrides: args.overrides,
        shard: args
            .shard
            .as_deref()
            .map(tddob::sweep::parse_shard)
            .transpose()?,
        jobs: jobs(args.jobs)?,
        out: args.out,
        stop: stop.clone(),
    };
    let rows = tddob::sweep::run(&options)?;
    let summary = options.out.join(tddob::output::SUMMARY_CSV);
    out_text(&format!(
        "{}wrote {}\n",
        tddob::sweep::report(&rows),
        one_line(&summary.display().to_string())
    ))
}

fn compare(args: CompareArgs, stop: &StopToken) -> Result<(), Error> {
    let out = match args.out {
        Some(out) => out,
        None => tddob::compare::default_out(&args.scene, &args.overrides)?,
    };
    let entries = tddob::compare::run(
        &args.scene,
        &args.controllers,
        &args.overrides,
        &out,
        !args.no_recording,
        stop,
    )?;
    out_text(&tddob::compare::table(&entries))
}

fn inspect(args: InspectArgs) -> Result<(), Error> {
    let report = tddob::inspect::inspect(&InspectOptions {
        urdf: args.urdf,
        package_paths: args.package_paths,
        locks: args.locked,
        q: args.q,
        qd: args.qd,
        inertia_repair: args.inertia_repair,
        inertia_floor: args.inertia_floor,
    })?;
    out_text(&match args.json {
        true => json(&report),
        false => tddob::inspect::text(&report),
    })
}

fn analyze(args: AnalyzeArgs, stop: &StopToken) -> Result<(), Error> {
    let options = AnalyzeOptions {
        overrides: args.overrides,
        samples: args.samples,
        stop: stop.clone(),
    };
    if let Some(dir) = &args.out {
        tddob::output::check_folder(dir)?;
    }
    let report = tddob::analyze::run(&args.scene, &options)?;
    if let Some(dir) = &args.out {
        tddob::analyze::write(&report, dir)?;
    }
    out_text(&match args.json {
        true => json(&report),
        false => tddob::analyze::text(&report),
    })
}

fn plot(args: PlotArgs) -> Result<(), Error> {
    let options = PlotOptions {
        relation: args.x.zip(args.y).map(|(x, y)| Relation {
            x,
            y,
            along: args.along,
        }),
        joints: args.joints,
        window: tddob::plot::window(&args.window)?,
        out: args.out,
    };
    wrote(&tddob::plot::plot(&args.dir, &options)?);
    Ok(())
}

fn paper(args: PaperArgs, stop: &StopToken) -> Result<(), Error> {
    let rows = tddob::paper::run(&PaperOptions {
        scenes: args.scenes,
        out: args.out.clone(),
        q_bandwidth: args.q_bandwidth,
        recording: !args.no_recording,
        stop: stop.clone(),
    })?;
    // The figure first: a stdout that cannot be written costs the table, never the figure.
    let figure = tddob::plot::paper_figure(&args.out, &rows)?;
    out_text(&tddob::paper::table(&rows))?;
    wrote(&figure);
    Ok(())
}

/// `value` as pretty JSON and a newline.
fn json(value: &impl serde::Serialize) -> String {
    format!(
        "{}\n",
        serde_json::to_string_pretty(value).expect("a report serialises")
    )
}

fn main() -> ExitCode {
    // Before any thread starts: what a run records does not depend on Rerun's variables.
    tddob::recording::environment::clear();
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
            err_line(&cli::error_line(&e));
            ExitCode::from(cli::exit_code(&e))
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown cause".into());
            err_line(&format!(
                "error: internal error ({}); the input reached a case tddob does not check yet: please report it with the scene",
                one_line(&what)
            ));
            ExitCode::from(2)
        }
    }
}
