//! The C and C++ examples, compiled by the system compiler against the library this test
//! build made (the staticlib for C, the cdylib for C++), run their 1 kHz loops, and every
//! torque and estimate they got through the C ABI equals the lab's law and estimator
//! recomputed here in Rust on the inputs they traced (hex floats), bit for bit.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use tddob_control::{JointCommand, JointSample, QFilter, Reference};
use tddob_lab::experiment::estimator::Estimator;
use tddob_lab::experiment::{
    controller_from_parameters, reference_at, LawParameters, LinearPlant, NominalModel,
};
use tddob_lab::scene::{self, EstimatorKind, Variant};
use tddob_lab::Measurement;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// Where cargo put this test and the library it was linked with (`target/debug/deps`).
fn deps() -> PathBuf {
    std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Compiles `source` with the system compiler `compiler` into `deps/../capi-examples/`.
fn compile(compiler: &str, source: &str, flags: &[&str], link: &[String]) -> PathBuf {
    let out_dir = deps().join("../capi-examples");
    std::fs::create_dir_all(&out_dir).unwrap();
    let name = Path::new(source).file_stem().unwrap();
    let binary = out_dir.join(name);
    let status = Command::new(compiler)
        .args(flags)
        .args(["-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-I"])
        .arg(repo("crates/capi/include"))
        .arg(repo(source))
        .args(link)
        .arg("-o")
        .arg(&binary)
        .status()
        .unwrap_or_else(|e| panic!("{compiler}: {e} (a C toolchain is needed to link Rust too)"));
    assert!(status.success(), "{compiler} {source}: {status}");
    binary
}

/// Runs an example; it exits 0 only when its loop rejected the disturbance (its own check).
fn run(binary: &Path, args: &[&Path]) -> String {
    let out = Command::new(binary).args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{}: {}\n{stdout}{}",
        binary.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// A C99 hex float as printf's `%a` writes it (finite values).
fn hex_float(s: &str) -> f64 {
    let (negative, s) = s.strip_prefix('-').map_or((false, s), |r| (true, r));
    let s = s.strip_prefix("0x").expect("0x");
    let (mantissa, exponent) = s.split_once('p').expect("p");
    let (whole, fraction) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let digits = u64::from_str_radix(&format!("{whole}{fraction}"), 16).unwrap();
    let exponent: i32 = exponent.parse::<i32>().unwrap() - 4 * fraction.len() as i32;
    // `digits` < 2^53 and a power of two: both conversions and the product are exact.
    let magnitude = digits as f64 * 2f64.powi(exponent);
    if negative {
        -magnitude
    } else {
        magnitude
    }
}

/// A trace: its header lines by key, then its samples, each a map of name → values.
struct Trace {
    header: HashMap<String, Vec<String>>,
    samples: Vec<HashMap<String, Vec<f64>>>,
}

impl Trace {
    fn read(path: &Path) -> Trace {
        let text = std::fs::read_to_string(path).unwrap();
        let mut trace = Trace {
            header: HashMap::new(),
            samples: Vec::new(),
        };
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let mut words = line.split_whitespace();
            let key = words.next().unwrap().to_string();
            let values: Vec<String> = words.map(str::to_string).collect();
            match (key.as_str(), trace.samples.last_mut()) {
                ("sample", _) => trace.samples.push(HashMap::new()),
                (_, Some(sample)) => {
                    sample.insert(key, values.iter().map(|v| hex_float(v)).collect());
                }
                (_, None) => {
                    trace.header.insert(key, values);
                }
            }
        }
        trace
    }

    fn word(&self, key: &str, i: usize) -> &str {
        &self.header[key][i]
    }

    fn numbers(&self, key: &str) -> Vec<f64> {
        self.header[key].iter().map(|v| hex_float(v)).collect()
    }
}

fn samples_of(s: &HashMap<String, Vec<f64>>, n: usize) -> Vec<JointSample> {
    (0..n)
        .map(|i| JointSample {
            position: s["q"][i],
            velocity: s["qd"][i],
            acceleration: s["qdd"][i],
            external_torque: 0.0,
        })
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_c_example_gets_the_labs_torque_and_estimate_bit_for_bit() {
    let library = deps().join("libtddob_capi.a");
    let link = [
        library.display().to_string(),
        "-lm".into(),
        "-lpthread".into(),
        "-ldl".into(),
    ];
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let binary = compile(
        &cc,
        "crates/capi/examples/c/two_mass_loop.c",
        &["-std=c11"],
        &link,
    );
    let trace_path = binary.with_extension("trace");
    let report = run(&binary, &[Path::new("--trace"), &trace_path]);
    assert!(report.contains("max |e|"), "{report}");
    let trace = Trace::read(&trace_path);

    // The law from the parameters it traced, by the lab's constructor.
    let n: usize = trace.word("joints", 0).parse().unwrap();
    let period = trace.numbers("period")[0];
    let q_filter = QFilter::LowPass {
        order: trace.word("q_filter", 0).parse().unwrap(),
        bandwidth: hex_float(trace.word("q_filter", 1)),
        discretisation: tddob_control::Discretisation::Exact,
    };
    assert_eq!(trace.word("q_filter", 2), "exact");
    let (kp, kd, m_hat, limit) = (
        trace.numbers("kp"),
        trace.numbers("kd"),
        trace.numbers("nominal_inertia"),
        trace.numbers("torque_limit"),
    );
    let law = controller_from_parameters(&LawParameters {
        variant: Variant::from_name(trace.word("variant", 0)).unwrap(),
        q_filter,
        kp: &kp,
        kd: &kd,
        nominal_inertia: &m_hat,
        torque_limit: &limit,
        wraps_position: &vec![false; n],
        switch_on: (0.0, 0.0),
        period,
    })
    .unwrap();
    assert_eq!(trace.word("estimator", 0), "momentum");
    let plants: Vec<LinearPlant> = trace
        .numbers("mass")
        .iter()
        .map(|&mass| LinearPlant {
            mass,
            damping: 0.0,
            stiffness: 0.0,
        })
        .collect();
    let bandwidth = trace.numbers("bandwidth");
    let estimator =
        Estimator::linear(EstimatorKind::Momentum, &plants, &bandwidth, None, period).unwrap();
    let nominal = NominalModel {
        arm: None,
        linear: None,
    };

    let mut state = None;
    let mut estimator_state = estimator.initial_state();
    let mut commands = vec![JointCommand::default(); n];
    assert_eq!(trace.samples.len(), 3000);
    for (k, s) in trace.samples.iter().enumerate() {
        let samples = samples_of(s, n);
        let references: Vec<Reference> = (0..n)
            .map(|i| Reference {
                position: s["q_ref"][i],
                velocity: s["qd_ref"][i],
                acceleration: s["qdd_ref"][i],
            })
            .collect();
        let state = state.get_or_insert_with(|| law.initial_state(&samples));
        let t = k as f64 * period;
        law.step(state, t, &references, &samples, &[0.0; 2], &mut commands);
        let tau: Vec<f64> = commands.iter().map(|c| c.torque).collect();
        assert_eq!(bits(&tau), bits(&s["tau"]), "tau at sample {k}");
        let measurement = Measurement {
            joints: samples.clone(),
        };
        estimator.update(&mut estimator_state, &nominal, &measurement, &s["tau_prev"]);
        assert_eq!(
            bits(&estimator_state.observer.estimate),
            bits(&s["tau_ext"]),
            "tau_ext^ at sample {k}"
        );
    }
}

#[test]
fn the_cpp_example_gets_the_labs_torque_and_estimate_bit_for_bit() {
    let dir = deps();
    let link = [
        format!("-L{}", dir.display()),
        "-ltddob_capi".into(),
        format!("-Wl,-rpath,{}", dir.display()),
    ];
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    let binary = compile(
        &cxx,
        "crates/capi/examples/cpp/effort_controller.cpp",
        &["-std=c++17"],
        &link,
    );
    let trace_path = binary.with_extension("trace");
    let scene_path = repo("scenes/paper/plant2-damped.toml");
    run(&binary, &[&scene_path, Path::new("--trace"), &trace_path]);
    let trace = Trace::read(&trace_path);

    // The scene's experiment as the lab builds it, with the override the example passed.
    let set = vec![trace.word("set", 0).to_string()];
    let loaded = scene::load(&scene_path, &set).unwrap();
    let (e, _plant) = tddob_lab::build(&loaded).unwrap();
    assert_eq!(e.period, 0.001);
    let mut state = None;
    let mut estimator_state = e.estimator.initial_state();
    let mut commands = vec![JointCommand::default(); 1];
    let mut previous = vec![0.0];
    assert_eq!(trace.samples.len(), 10000);
    for (k, s) in trace.samples.iter().enumerate() {
        let samples = samples_of(s, 1);
        let t = k as f64 * e.period;
        let references = [reference_at(&e.references[0], t, e.period)];
        let state = state.get_or_insert_with(|| e.controller.initial_state(&samples));
        e.controller
            .step(state, t, &references, &samples, &[0.0], &mut commands);
        assert_eq!(
            commands[0].torque.to_bits(),
            s["tau"][0].to_bits(),
            "tau at {k}"
        );
        let measurement = Measurement { joints: samples };
        e.estimator
            .update(&mut estimator_state, &e.nominal, &measurement, &previous);
        assert_eq!(
            bits(&estimator_state.observer.estimate),
            bits(&s["tau_ext"]),
            "tau_ext^ at {k}"
        );
        previous[0] = commands[0].torque;
    }
}
