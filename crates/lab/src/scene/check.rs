//! What a scene may say: every number finite (infinity only where it means "never"), every
//! value in range, every size a scene controls bounded before anything runs. Checks that need
//! the plant (joint and link names) are made where the plant is built.

use super::contradictions;
use super::{
    DiscretisationSpec, DisturbanceSpec, LoadedScene, NominalInertia, ObstacleSpec, PayloadSpec,
    PerJoint, PlantSpec, QFilterSpec, ReferenceSpec, Scene, UrdfSpec,
};
use crate::error::{Error, Kind};

/// Most control samples in one run (about 33 min at 1 kHz): the outputs hold one row per sample.
pub const MAX_SAMPLES: f64 = 2e6;
/// Most physics steps in one run (about 7 min of Panda at 20 µs a step).
pub const MAX_PHYSICS_STEPS: f64 = 2e7;
/// Most physics steps per control period.
pub const MAX_SUBSTEPS: f64 = 1e4;
/// Most Rapier solver iterations per physics step.
pub const MAX_SOLVER_ITERATIONS: usize = 64;
/// Longest actuation delay, control samples. The pre-run analysis holds one state per delayed
/// sample and its cost grows as the cube of the delay: about 1 s at 50 samples (7 s at 100,
/// a minute at 200).
pub const MAX_ACTUATION_DELAY: usize = 50;
/// Heaviest payload, kg (ten tonnes: far beyond any arm, far below where the physics loses
/// its digits).
pub const MAX_PAYLOAD_MASS: f64 = 1e4;
/// Farthest a payload's centre of mass may lie from its link's frame, m (per coordinate).
pub const MAX_PAYLOAD_OFFSET: f64 = 10.0;
/// Largest principal moment of a payload, kg·m².
pub const MAX_PAYLOAD_INERTIA: f64 = 1e4;
/// Largest `ω·T` (rad) of a low-pass Q or an estimator bandwidth: the Nyquist frequency `π/T`.
/// Past it a Tustin Q is no low-pass at all and an estimator passes its raw measurement
/// through.
pub const MAX_BANDWIDTH_PERIOD: f64 = std::f64::consts::PI;
/// Largest λ of the contact wrench's damped pseudo-inverse, N·m: far above it the damping,
/// not the torques, sets the estimate (it shrinks to 0, and λ² overflows beyond ~1e154).
pub const MAX_WRENCH_DAMPING: f64 = 1e3;
/// Most entries in each list and table of a scene (disturbances, payloads, obstacles,
/// wrenches, waypoints, metric windows, per-joint values): each metric window adds a row of
/// figures per joint to every output.
pub const MAX_ENTRIES: usize = 1_000;

/// Fields of a list entry whose value may be infinite: the end of something that never ends.
const INFINITE_OK: [&str; 2] = ["detach", "end"];
/// A table whose value, or whose joints' values, may be infinite: no limit.
const NO_LIMIT: &str = "controller.torque_limit";

/// What is wrong where in a TOML tree: the field's dotted path, the kind, the sentence.
type Fault = (String, Kind, String);

/// Every float in the TOML tree is finite, except `+inf` as a list entry's `detach` or `end`
/// (`payload[0].detach`, `wrench[1].end`) and in `controller.torque_limit` (by joint too), and
/// no list or table holds more than [`MAX_ENTRIES`]. The exception goes by the field's place, not its
/// name: a joint named `end` in `plant.initial_position` is checked like any other.
pub fn finite_numbers(table: &toml::Table) -> Result<(), Fault> {
    fn walk(value: &toml::Value, path: &str, infinite_ok: bool) -> Result<(), Fault> {
        match value {
            toml::Value::Float(v) if v.is_nan() => Err((
                path.to_string(),
                Kind::NotFinite,
                "must be a number, got NaN".into(),
            )),
            toml::Value::Float(v) if v.is_infinite() && !(infinite_ok && *v > 0.0) => Err((
                path.to_string(),
                Kind::NotFinite,
                format!("must be finite, got {v}"),
            )),
            toml::Value::Table(t) if t.len() > MAX_ENTRIES => Err((
                path.to_string(),
                Kind::TooLarge,
                format!(
                    "has {} entries, more than the limit of {MAX_ENTRIES}",
                    t.len()
                ),
            )),
            toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| {
                let child = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let ok = child == NO_LIMIT
                    || path == NO_LIMIT
                    || (path.ends_with(']') && INFINITE_OK.contains(&k.as_str()));
                walk(v, &child, ok)
            }),
            toml::Value::Array(a) => {
                if a.len() > MAX_ENTRIES {
                    return Err((
                        path.to_string(),
                        Kind::TooLarge,
                        format!(
                            "has {} entries, more than the limit of {MAX_ENTRIES}",
                            a.len()
                        ),
                    ));
                }
                a.iter()
                    .enumerate()
                    .try_for_each(|(i, v)| walk(v, &format!("{path}[{i}]"), false))
            }
            _ => Ok(()),
        }
    }
    table.iter().try_for_each(|(k, v)| walk(v, k, false))
}

/// The range checks of a typed scene that need no plant.
pub fn ranges(scene: &LoadedScene) -> Result<(), Error> {
    let s = &scene.scene;
    let err = |field: &str, kind: Kind, message: String| Err(scene.error(field, kind, message));
    let name = scene.name();
    if let Some(why) = not_a_name(&name) {
        return match &s.name {
            Some(_) => err("name", Kind::WrongType, format!("`{name}` is not a name: {why}")),
            None => err(
                "name", Kind::WrongType,
                format!(
                    "the default name `{name}` (the scene file's stem) is not a name: {why}; give the scene a `name`"
                ),
            ),
        };
    }
    positive(scene, "duration", s.duration)?;
    positive(scene, "control_period", s.control_period)?;
    if s.control_period > s.duration {
        return err(
            "control_period",
            Kind::Inconsistent,
            format!(
                "{} s is longer than the run (duration = {} s): not one sample would run",
                s.control_period, s.duration
            ),
        );
    }
    let samples = (s.duration / s.control_period).round();
    if samples > MAX_SAMPLES {
        return err(
            "duration", Kind::TooLarge,
            format!(
                "{samples:e} control samples (duration / control_period) exceed the limit of {MAX_SAMPLES:e}; split the run"
            ),
        );
    }
    match &s.plant {
        PlantSpec::Linear(linear) => {
            // The linear plant is integrated by RK4 in substeps of at most MAX_SUBSTEP.
            let substeps = (s.duration / tddob_sim::linear::MAX_SUBSTEP).ceil();
            if substeps > MAX_PHYSICS_STEPS {
                return err(
                    "duration", Kind::TooLarge,
                    format!(
                        "{substeps:e} integration steps of the linear plant (duration / {} s) exceed the limit of {MAX_PHYSICS_STEPS:e}; split the run",
                        tddob_sim::linear::MAX_SUBSTEP
                    ),
                );
            }
            positive(scene, "plant.mass", linear.mass)?;
            non_negative(scene, "plant.damping", linear.damping)?;
            non_negative(scene, "plant.stiffness", linear.stiffness)?;
        }
        PlantSpec::Urdf(spec) => urdf(scene, spec, samples)?,
    }
    contradictions::whole_periods(scene)?;
    contradictions::locked_or_started(scene)?;
    sensors(scene)?;
    references(scene)?;
    controller(scene)?;
    for (i, d) in s.disturbance.iter().enumerate() {
        disturbance(scene, &format!("disturbance[{i}]"), d)?;
    }
    for (i, p) in s.payload.iter().enumerate() {
        payload(scene, &format!("payload[{i}]"), p)?;
    }
    for (i, o) in s.obstacle.iter().enumerate() {
        obstacle(scene, &format!("obstacle[{i}]"), o)?;
    }
    for (i, w) in s.wrench.iter().enumerate() {
        window(
            scene,
            &format!("wrench[{i}]"),
            w.start,
            w.end,
            "start",
            "end",
        )?;
    }
    contradictions::events_on_samples(scene)?;
    estimator(scene)?;
    non_negative(
        scene,
        "estimator.wrench_damping",
        s.estimator.wrench_damping,
    )?;
    if s.estimator.wrench_damping > MAX_WRENCH_DAMPING {
        return Err(scene.error(
            "estimator.wrench_damping", Kind::OutOfRange,
            format!(
                "must be at most {MAX_WRENCH_DAMPING} N·m (it only regularises the pseudo-inverse near a singularity), got {:e}",
                s.estimator.wrench_damping
            ),
        ));
    }
    for (name, [start, end]) in &s.metrics.windows {
        let field = format!("metrics.windows.{name}");
        if reserved_window(name) {
            return err(
                &field, Kind::Inconsistent,
                format!(
                    "`{name}` is a window tddob computes itself (all, before_switch_on, after_switch_on, payload<i>_before, payload<i>_during, payload<i>_after); give yours another name"
                ),
            );
        }
        if start >= end {
            return err(
                &field,
                Kind::Inconsistent,
                format!("must be [start, end] with start < end, got [{start}, {end}]"),
            );
        }
    }
    Ok(())
}

/// True for the names of the windows tddob adds itself: a scene's window of that name would
/// replace them in every figure that run, sweep and check report.
pub fn reserved_window(name: &str) -> bool {
    if ["all", "before_switch_on", "after_switch_on"].contains(&name) {
        return true;
    }
    let Some(rest) = name.strip_prefix("payload") else {
        return false;
    };
    let digits = rest.chars().take_while(char::is_ascii_digit).count();
    digits > 0 && ["_before", "_during", "_after"].contains(&&rest[digits..])
}

/// Why `name` cannot name an output folder or baseline, if it cannot.
fn not_a_name(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("it is empty")
    } else if name == "." || name == ".." || name.starts_with('.') {
        Some("it starts with a dot")
    } else if name.contains(['/', '\\', ':']) || name.chars().any(char::is_control) {
        Some("names may not contain /, \\, : or control characters")
    } else if name.len() > 200 {
        Some("it is longer than 200 bytes")
    } else {
        None
    }
}

/// True when a control sample `k·T` (k < samples) lies in `[start, end)`.
pub fn has_sample(s: &Scene, start: f64, end: f64) -> bool {
    let t = s.control_period;
    let samples = (s.duration / t).round();
    let first = (start / t - 1e-6).ceil().max(0.0);
    first < samples && first * t < end - 1e-9 * t
}

pub(crate) fn positive(scene: &LoadedScene, field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(scene.error(
            field,
            Kind::OutOfRange,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}

pub(crate) fn non_negative(scene: &LoadedScene, field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(scene.error(
            field,
            Kind::OutOfRange,
            format!("must be finite and >= 0, got {value}"),
        ))
    }
}

/// A `[start, end)` window that must lie at least partly inside the run.
fn window(
    scene: &LoadedScene,
    field: &str,
    start: f64,
    end: f64,
    start_key: &str,
    end_key: &str,
) -> Result<(), Error> {
    let s = &scene.scene;
    if start < 0.0 {
        return Err(scene.error(
            format!("{field}.{start_key}"),
            Kind::OutOfRange,
            format!("must be >= 0 s, got {start}"),
        ));
    }
    if end <= start {
        return Err(scene.error(
            format!("{field}.{end_key}"),
            Kind::Inconsistent,
            format!("must be after {start_key} = {start} s, got {end}"),
        ));
    }
    if !has_sample(s, start, end) {
        return Err(scene.error(
            format!("{field}.{start_key}"), Kind::Inconsistent,
            format!(
                "[{start}, {end}) s holds no control sample of the run (0 … {} s): it would never act",
                s.duration
            ),
        ));
    }
    Ok(())
}

fn urdf(scene: &LoadedScene, spec: &UrdfSpec, samples: f64) -> Result<(), Error> {
    let s = &scene.scene;
    let base = scene.path.parent().unwrap_or(std::path::Path::new("."));
    let file = base.join(&spec.urdf);
    if let Some(why) = tddob_model::files::not_a_file(&file) {
        return Err(scene.error(
            "plant.urdf",
            Kind::File,
            format!("{}: {why}", file.display()),
        ));
    }
    positive(scene, "plant.physics_dt", spec.physics_dt)?;
    let substeps = (s.control_period / spec.physics_dt).round();
    if substeps > MAX_SUBSTEPS {
        return Err(scene.error(
            "plant.physics_dt",
            Kind::TooLarge,
            format!(
                "{substeps:e} physics steps per control period exceed the limit of {MAX_SUBSTEPS:e}"
            ),
        ));
    }
    if samples * substeps > MAX_PHYSICS_STEPS {
        return Err(scene.error(
            "plant.physics_dt", Kind::TooLarge,
            format!(
                "{:e} physics steps (duration / physics_dt) exceed the limit of {MAX_PHYSICS_STEPS:e}; split the run",
                samples * substeps
            ),
        ));
    }
    if !(1..=MAX_SOLVER_ITERATIONS).contains(&spec.solver_iterations) {
        return Err(scene.error(
            "plant.solver_iterations",
            Kind::OutOfRange,
            format!(
                "must be 1 … {MAX_SOLVER_ITERATIONS}, got {}",
                spec.solver_iterations
            ),
        ));
    }
    if (1..4).contains(&spec.hull_vertices) {
        return Err(scene.error(
            "plant.hull_vertices",
            Kind::OutOfRange,
            format!(
                "a hull needs at least 4 vertices (0 keeps the full hull), got {}",
                spec.hull_vertices
            ),
        ));
    }
    positive(scene, "plant.mass_scale", spec.mass_scale)?;
    positive(scene, "plant.inertia_floor", spec.inertia_floor)?;
    if spec.inertia_floor >= 1.0 {
        return Err(scene.error(
            "plant.inertia_floor",
            Kind::OutOfRange,
            format!(
                "is a fraction of a link's largest principal moment and must be < 1, got {}",
                spec.inertia_floor
            ),
        ));
    }
    if let Some(linear) = &spec.linear {
        positive(scene, "plant.linear.mass", linear.mass)?;
        non_negative(scene, "plant.linear.damping", linear.damping)?;
        non_negative(scene, "plant.linear.stiffness", linear.stiffness)?;
    }
    Ok(())
}

/// Largest sensor noise σ and accelerometer bias magnitude (rad, rad/s, rad/s²; m, m/s, m/s²):
/// past it a reading overflows the arithmetic long before it means anything.
pub const MAX_SENSOR_NOISE: f64 = 1e6;

fn sensors(scene: &LoadedScene) -> Result<(), Error> {
    let sensors = &scene.scene.sensors;
    let bounded = |field: &str, v: f64| {
        if v.abs() > MAX_SENSOR_NOISE {
            return Err(scene.error(
                field,
                Kind::OutOfRange,
                format!("{v:e} is past the bound of {MAX_SENSOR_NOISE:e} this tool holds"),
            ));
        }
        Ok(())
    };
    for (key, value) in [
        ("position_noise", &sensors.position_noise),
        ("velocity_noise", &sensors.velocity_noise),
        ("acceleration_noise", &sensors.acceleration_noise),
    ] {
        for (field, sigma) in entries(&format!("sensors.{key}"), value) {
            non_negative(scene, &field, sigma)?;
            bounded(&field, sigma)?;
        }
    }
    for (field, bias) in entries("sensors.accelerometer_bias", &sensors.accelerometer_bias) {
        if !bias.is_finite() {
            return Err(scene.error(
                field,
                Kind::NotFinite,
                format!("must be finite, got {bias}"),
            ));
        }
        bounded(&field, bias)?;
    }
    if sensors.actuation_delay > MAX_ACTUATION_DELAY {
        return Err(scene.error(
            "sensors.actuation_delay", Kind::TooLarge,
            format!(
                "{} samples exceed the limit of {MAX_ACTUATION_DELAY}: the pre-run analysis of the loop grows as the cube of the delay (about 1 s at {MAX_ACTUATION_DELAY})",
                sensors.actuation_delay
            ),
        ));
    }
    Ok(())
}

fn references(scene: &LoadedScene) -> Result<(), Error> {
    for (joint, r) in &scene.scene.reference {
        let field = format!("reference.{joint}");
        match r {
            ReferenceSpec::Sine { frequency, .. } => {
                non_negative(scene, &format!("{field}.frequency"), *frequency)?
            }
            ReferenceSpec::MinJerk { waypoints } => {
                let increasing = waypoints.windows(2).all(|w| w[0][0] < w[1][0]);
                if waypoints.is_empty() || !increasing {
                    return Err(scene.error(
                        format!("{field}.waypoints"),
                        Kind::Inconsistent,
                        "needs [time, position] pairs with strictly increasing times",
                    ));
                }
            }
            ReferenceSpec::Hold { .. } | ReferenceSpec::Step { .. } => {}
        }
    }
    Ok(())
}

/// The entries of a per-joint table, each named by its joint; a single number as itself.
fn entries(field: &str, value: &PerJoint) -> Vec<(String, f64)> {
    match value {
        PerJoint::All(v) => vec![(field.to_string(), *v)],
        PerJoint::Each(table) => table
            .iter()
            .map(|(joint, v)| (format!("{field}.{joint}"), *v))
            .collect(),
    }
}

/// A per-joint table's entries (a single number is checked where the plant is built).
fn each(field: &str, value: &PerJoint) -> Vec<(String, f64)> {
    match value {
        PerJoint::All(_) => Vec::new(),
        PerJoint::Each(_) => entries(field, value),
    }
}

/// A bandwidth (rad/s) past the Nyquist frequency `π/T` of a control period `T` (s).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "{omega:e} rad/s is past the Nyquist frequency π/T = {:.4e} rad/s of the control period ({period} s)",
    MAX_BANDWIDTH_PERIOD / period
)]
pub struct PastNyquist {
    pub omega: f64,
    pub period: f64,
}

/// A bandwidth `omega` (rad/s) that the control period `period` (s) can represent: `ω·T` at
/// most π; the error is for the caller to name the field.
pub fn within_nyquist(omega: f64, period: f64) -> Result<(), PastNyquist> {
    if omega * period > MAX_BANDWIDTH_PERIOD {
        return Err(PastNyquist { omega, period });
    }
    Ok(())
}

/// [`within_nyquist`] for the scene's `field`, with `what` the consequence.
fn below_nyquist(scene: &LoadedScene, field: &str, omega: f64, what: &str) -> Result<(), Error> {
    within_nyquist(omega, scene.scene.control_period)
        .map_err(|message| scene.error(field, Kind::Inconsistent, format!("{message}: {what}")))
}

fn controller(scene: &LoadedScene) -> Result<(), Error> {
    let c = &scene.scene.controller;
    for (key, value) in [("kp", &c.kp), ("kd", &c.kd)] {
        for (field, v) in each(&format!("controller.{key}"), value) {
            non_negative(scene, &field, v)?;
        }
    }
    if let NominalInertia::Given(m) = &c.nominal_inertia {
        for (field, v) in each("controller.nominal_inertia", m) {
            positive(scene, &field, v)?;
        }
    }
    if let Some(limit) = &c.torque_limit {
        for (field, v) in each("controller.torque_limit", limit) {
            if v.is_nan() || v <= 0.0 {
                return Err(scene.error(
                    field,
                    Kind::OutOfRange,
                    format!("must be > 0 (inf for none), got {v}"),
                ));
            }
        }
    }
    if let QFilterSpec::LowPass {
        bandwidth,
        discretisation: DiscretisationSpec::Tustin,
        ..
    } = c.q_filter
    {
        below_nyquist(
            scene,
            "controller.q_filter.bandwidth",
            bandwidth,
            "a Tustin low-pass there is no low-pass (its estimate vanishes); lower it, or use discretisation = \"exact\"",
        )?;
    }
    positive(scene, "controller.nominal_scale", c.nominal_scale)?;
    non_negative(scene, "controller.switch_on_ramp", c.switch_on_ramp)?;
    if c.switch_on_time < 0.0 {
        return Err(scene.error(
            "controller.switch_on_time",
            Kind::OutOfRange,
            format!("must be >= 0 s, got {}", c.switch_on_time),
        ));
    }
    Ok(())
}

fn estimator(scene: &LoadedScene) -> Result<(), Error> {
    let e = &scene.scene.estimator;
    // The default K (50 rad/s) is not the scene's choice: at a period too long for it the
    // estimate is merely unfiltered.
    let chosen = e.bandwidth != PerJoint::All(super::DEFAULT_ESTIMATOR_BANDWIDTH);
    for (field, k) in entries("estimator.bandwidth", &e.bandwidth) {
        positive(scene, &field, k)?;
        if !chosen {
            continue;
        }
        below_nyquist(
            scene,
            &field,
            k,
            "the estimate would pass its raw measurement through, no low-pass at all",
        )?;
    }
    if let Some(threshold) = &e.threshold {
        for (field, v) in each("estimator.threshold", threshold) {
            positive(scene, &field, v)?;
        }
    }
    Ok(())
}

fn disturbance(scene: &LoadedScene, field: &str, d: &DisturbanceSpec) -> Result<(), Error> {
    match d {
        DisturbanceSpec::Step { start, end, .. } => {
            window(scene, field, *start, *end, "start", "end")
        }
        DisturbanceSpec::Sine {
            start, frequency, ..
        } => {
            non_negative(scene, &format!("{field}.frequency"), *frequency)?;
            window(scene, field, *start, f64::INFINITY, "start", "start")
        }
    }
}

fn payload(scene: &LoadedScene, field: &str, p: &PayloadSpec) -> Result<(), Error> {
    positive(scene, &format!("{field}.mass"), p.mass)?;
    if p.mass > MAX_PAYLOAD_MASS {
        return Err(scene.error(
            format!("{field}.mass"),
            Kind::OutOfRange,
            format!(
                "{:e} kg is more than the limit of {MAX_PAYLOAD_MASS:e} kg",
                p.mass
            ),
        ));
    }
    for (i, c) in p.com.iter().enumerate() {
        if c.abs() > MAX_PAYLOAD_OFFSET {
            return Err(scene.error(
                format!("{field}.com[{i}]"),
                Kind::OutOfRange,
                format!(
                    "{c:e} m is farther from the link than the limit of {MAX_PAYLOAD_OFFSET} m"
                ),
            ));
        }
    }
    for (i, moment) in p.inertia.iter().enumerate() {
        if *moment > MAX_PAYLOAD_INERTIA {
            return Err(scene.error(
                format!("{field}.inertia[{i}]"),
                Kind::OutOfRange,
                format!("{moment:e} kg·m² is more than the limit of {MAX_PAYLOAD_INERTIA:e} kg·m²"),
            ));
        }
    }
    let [a, b, c] = p.inertia;
    if p.inertia.iter().any(|v| *v < 0.0) || a + b < c || b + c < a || a + c < b {
        return Err(scene.error(
            format!("{field}.inertia"), Kind::Inconsistent,
            format!(
                "principal moments [{a}, {b}, {c}] kg·m² are not a rigid body's: each must be >= 0 and no larger than the sum of the other two"
            ),
        ));
    }
    window(scene, field, p.attach, p.detach, "attach", "detach")
}

fn obstacle(scene: &LoadedScene, field: &str, o: &ObstacleSpec) -> Result<(), Error> {
    let (dimensions, friction): (Vec<(&str, f64)>, f64) = match o {
        ObstacleSpec::Box {
            half_extents,
            friction,
            ..
        } => (
            ["half_extents[0]", "half_extents[1]", "half_extents[2]"]
                .into_iter()
                .zip(*half_extents)
                .collect(),
            *friction,
        ),
        ObstacleSpec::Sphere {
            radius, friction, ..
        } => (vec![("radius", *radius)], *friction),
        ObstacleSpec::Cylinder {
            radius,
            length,
            friction,
            ..
        } => (vec![("radius", *radius), ("length", *length)], *friction),
    };
    for (key, value) in dimensions {
        positive(scene, &format!("{field}.{key}"), value)?;
    }
    non_negative(scene, &format!("{field}.friction"), friction)
}
