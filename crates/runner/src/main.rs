//! `tddob`: robot-arm disturbance experiments from the command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use tddob::paper::{self, PaperOptions};
use tddob::recording::Viewer;
use tddob::{compare, inspect, run_scene, scene, Error, RunOptions};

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
        /// Print JSON (keys: joints, links, mass_matrix, gravity_torque, free_acceleration, ...).
        #[arg(long)]
        json: bool,
    },
    /// The paper's Section 3: every plant scene under every DOB variant, as a table.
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

fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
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
                },
            )?;
            for (joint, m) in &report.metrics.joints {
                println!(
                    "{joint}: rms|e| {:.3e}, steady-state e {:.3e}, peak |tau| {:.3e}",
                    m.windows["all"].rms_error, m.steady_state_error, m.peak_torque
                );
            }
            println!("wrote {}", report.out.display());
            Ok(())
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
            let entries = compare::run(&path, &controllers, &overrides, &out, !no_recording)?;
            print!("{}", compare::table(&entries));
            Ok(())
        }
        Command::Inspect {
            urdf,
            package_paths,
            locked,
            q,
            json,
        } => {
            let report = inspect::inspect(&urdf, &package_paths, &locked, &q)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report).expect("report serialises"));
            } else {
                print!("{}", inspect::text(&report));
            }
            Ok(())
        }
        Command::Paper {
            scenes,
            out,
            q_bandwidth,
            no_recording,
        } => {
            let rows = paper::run(&PaperOptions {
                scenes,
                out,
                q_bandwidth,
                recording: !no_recording,
            })?;
            print!("{}", paper::table(&rows));
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
