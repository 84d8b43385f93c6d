//! What a scene may say: every number finite (infinity only where it means "never"), every
//! value in range, every size a scene controls bounded before anything runs. Checks that need
//! the plant (joint and link names) are made where the plant is built.

use super::{
    DisturbanceSpec, LoadedScene, ObstacleSpec, PayloadSpec, PlantSpec, ReferenceSpec, Scene,
    UrdfSpec,
};
use crate::error::Error;

/// Most control samples in one run (about 33 min at 1 kHz): the outputs hold one row per sample.
pub const MAX_SAMPLES: f64 = 2e6;
/// Most physics steps in one run (about 7 min of Panda at 20 µs a step).
pub const MAX_PHYSICS_STEPS: f64 = 2e7;
/// Most physics steps per control period.
pub const MAX_SUBSTEPS: f64 = 1e4;
/// Most Rapier solver iterations per physics step.
pub const MAX_SOLVER_ITERATIONS: usize = 64;
/// Longest actuation delay, control samples (it is a buffer of that many torques per joint).
pub const MAX_ACTUATION_DELAY: usize = 10_000;
/// Largest λ of the contact wrench's damped pseudo-inverse, N·m: far above it the damping,
/// not the torques, sets the estimate (it shrinks to 0, and λ² overflows beyond ~1e154).
pub const MAX_WRENCH_DAMPING: f64 = 1e3;
/// Most entries in each list of a scene (disturbances, payloads, obstacles, wrenches,
/// waypoints, windows).
pub const MAX_ENTRIES: usize = 1_000;

/// Keys whose value may be infinite: the end of something that never ends, or no limit.
const INFINITE_OK: [&str; 3] = ["detach", "end", "torque_limit"];

/// Every float in the TOML tree is finite, except `+inf` under [`INFINITE_OK`] keys; the error
/// is the dotted path of the field and what is wrong.
pub fn finite_numbers(table: &toml::Table) -> Result<(), (String, String)> {
    fn walk(value: &toml::Value, path: &str, infinite_ok: bool) -> Result<(), (String, String)> {
        match value {
            toml::Value::Float(v) if v.is_nan() => {
                Err((path.to_string(), "must be a number, got NaN".into()))
            }
            toml::Value::Float(v) if v.is_infinite() && !(infinite_ok && *v > 0.0) => {
                Err((path.to_string(), format!("must be finite, got {v}")))
            }
            toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| {
                let path = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                walk(v, &path, infinite_ok || INFINITE_OK.contains(&k.as_str()))
            }),
            toml::Value::Array(a) => {
                if a.len() > MAX_ENTRIES {
                    return Err((
                        path.to_string(),
                        format!(
                            "has {} entries, more than the limit of {MAX_ENTRIES}",
                            a.len()
                        ),
                    ));
                }
                a.iter()
                    .enumerate()
                    .try_for_each(|(i, v)| walk(v, &format!("{path}[{i}]"), infinite_ok))
            }
            _ => Ok(()),
        }
    }
    table
        .iter()
        .try_for_each(|(k, v)| walk(v, k, INFINITE_OK.contains(&k.as_str())))
}

/// The range checks of a typed scene that need no plant.
pub fn ranges(scene: &LoadedScene) -> Result<(), Error> {
    let s = &scene.scene;
    let err = |field: &str, message: String| Err(scene.error(field, message));
    if let Some(name) = &s.name {
        if let Some(why) = not_a_name(name) {
            return err("name", format!("`{name}` is not a name: {why}"));
        }
    }
    positive(scene, "duration", s.duration)?;
    positive(scene, "control_period", s.control_period)?;
    if s.control_period > s.duration {
        return err(
            "control_period",
            format!(
                "{} s is longer than the run (duration = {} s): not one sample would run",
                s.control_period, s.duration
            ),
        );
    }
    let samples = (s.duration / s.control_period).round();
    if samples > MAX_SAMPLES {
        return err(
            "duration",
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
                    "duration",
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
    non_negative(
        scene,
        "estimator.wrench_damping",
        s.estimator.wrench_damping,
    )?;
    if s.estimator.wrench_damping > MAX_WRENCH_DAMPING {
        return Err(scene.error(
            "estimator.wrench_damping",
            format!(
                "must be at most {MAX_WRENCH_DAMPING} N·m (it only regularises the pseudo-inverse near a singularity), got {:e}",
                s.estimator.wrench_damping
            ),
        ));
    }
    for (name, [start, end]) in &s.metrics.windows {
        let field = format!("metrics.windows.{name}");
        if start >= end {
            return err(
                &field,
                format!("must be [start, end] with start < end, got [{start}, {end}]"),
            );
        }
    }
    Ok(())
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
        Err(scene.error(field, format!("must be finite and > 0, got {value}")))
    }
}

pub(crate) fn non_negative(scene: &LoadedScene, field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(scene.error(field, format!("must be finite and >= 0, got {value}")))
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
            format!("must be >= 0 s, got {start}"),
        ));
    }
    if end <= start {
        return Err(scene.error(
            format!("{field}.{end_key}"),
            format!("must be after {start_key} = {start} s, got {end}"),
        ));
    }
    if !has_sample(s, start, end) {
        return Err(scene.error(
            format!("{field}.{start_key}"),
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
    positive(scene, "plant.physics_dt", spec.physics_dt)?;
    let substeps = (s.control_period / spec.physics_dt).round();
    if substeps > MAX_SUBSTEPS {
        return Err(scene.error(
            "plant.physics_dt",
            format!(
                "{substeps:e} physics steps per control period exceed the limit of {MAX_SUBSTEPS:e}"
            ),
        ));
    }
    if samples * substeps > MAX_PHYSICS_STEPS {
        return Err(scene.error(
            "plant.physics_dt",
            format!(
                "{:e} physics steps (duration / physics_dt) exceed the limit of {MAX_PHYSICS_STEPS:e}; split the run",
                samples * substeps
            ),
        ));
    }
    if !(1..=MAX_SOLVER_ITERATIONS).contains(&spec.solver_iterations) {
        return Err(scene.error(
            "plant.solver_iterations",
            format!(
                "must be 1 … {MAX_SOLVER_ITERATIONS}, got {}",
                spec.solver_iterations
            ),
        ));
    }
    if (1..4).contains(&spec.hull_vertices) {
        return Err(scene.error(
            "plant.hull_vertices",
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

fn sensors(scene: &LoadedScene) -> Result<(), Error> {
    let sensors = &scene.scene.sensors;
    for (key, value) in [
        ("position_noise", sensors.position_noise),
        ("velocity_noise", sensors.velocity_noise),
        ("acceleration_noise", sensors.acceleration_noise),
    ] {
        non_negative(scene, &format!("sensors.{key}"), value)?;
    }
    if sensors.actuation_delay > MAX_ACTUATION_DELAY {
        return Err(scene.error(
            "sensors.actuation_delay",
            format!(
                "{} samples exceed the limit of {MAX_ACTUATION_DELAY}",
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
                        "needs [time, position] pairs with strictly increasing times",
                    ));
                }
            }
            ReferenceSpec::Hold { .. } | ReferenceSpec::Step { .. } => {}
        }
    }
    Ok(())
}

fn controller(scene: &LoadedScene) -> Result<(), Error> {
    let c = &scene.scene.controller;
    positive(scene, "controller.nominal_scale", c.nominal_scale)?;
    non_negative(scene, "controller.switch_on_ramp", c.switch_on_ramp)?;
    if c.switch_on_time < 0.0 {
        return Err(scene.error(
            "controller.switch_on_time",
            format!("must be >= 0 s, got {}", c.switch_on_time),
        ));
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
    let [a, b, c] = p.inertia;
    if p.inertia.iter().any(|v| *v < 0.0) || a + b < c || b + c < a || a + c < b {
        return Err(scene.error(
            format!("{field}.inertia"),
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
