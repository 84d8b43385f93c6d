//! The `[sensors]` section: noise, encoders, where q̇ and q̈ come from (per joint), latency and
//! actuation delay.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::values::{JointValues, PerJoint};

/// The sensors: encoders, velocity and acceleration sources, noise (standard deviations),
/// latency and actuation delay.
///
/// Per joint: `encoder_resolution`, `velocity`, `acceleration`, the three noises and
/// `accelerometer_bias` each take one value for every joint, or a table by joint name whose
/// joints left out get the default. Global: `measurement_delay`, `actuation_delay` and `seed`
/// (one bus carries every joint's samples and commands; one generator draws all the noise).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a [sensors] table (encoder_resolution, velocity, acceleration, noise, delays, seed)"
)]
pub struct SensorSpec {
    /// rad (m); a joint left out of a table: 0.
    #[serde(default = "no_noise")]
    pub position_noise: PerJoint,
    /// rad/s (m/s), of the velocity sensor; a joint left out of a table: 0.
    #[serde(default = "no_noise")]
    pub velocity_noise: PerJoint,
    /// rad/s² (m/s²), of the accelerometer; a joint left out of a table: 0.
    #[serde(default = "no_noise")]
    pub acceleration_noise: PerJoint,
    /// Control samples between a command and its application (every joint).
    #[serde(default)]
    pub actuation_delay: usize,
    /// Seed of the noise (one generator for every joint).
    #[serde(default)]
    pub seed: u64,
    /// Encoder counts per revolution (per metre on a prismatic joint) that quantize q; none:
    /// q is not quantized; a joint left out of a table reads its exact q.
    #[serde(default)]
    pub encoder_resolution: Option<PerJoint>,
    /// Where q̇ comes from: a velocity sensor (with `velocity_noise`), the encoder's backward
    /// difference, or a filtered differentiator of it; a joint left out of a table: the sensor.
    #[serde(default = "default_velocity_sensor")]
    pub velocity: PerJointDerivative,
    /// Where the measured q̈ (`td-direct`'s, and the CSV's `qdd_meas`) comes from: an
    /// accelerometer (with `acceleration_noise` and `accelerometer_bias`), the backward
    /// difference of the measured q̇, or a filtered differentiator of it; a joint left out of
    /// a table: the accelerometer.
    #[serde(default = "default_acceleration_sensor")]
    pub acceleration: PerJointDerivative,
    /// Constant accelerometer bias, rad/s² (m/s²); a joint left out of a table: 0.
    #[serde(default = "no_noise")]
    pub accelerometer_bias: PerJoint,
    /// Control samples between a sample and the controller seeing it (latency, every joint).
    #[serde(default)]
    pub measurement_delay: usize,
}

/// A derivative sensor: `"measured"` (`velocity`) or `"accelerometer"` (`acceleration`),
/// `"difference"`, or `{ type = "filtered", bandwidth = ω }` (rad/s).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "must be a sensor (\"measured\" for sensors.velocity, \"accelerometer\" for sensors.acceleration), \"difference\", or { type = \"filtered\", bandwidth = ω } with ω in rad/s"
)]
pub enum DerivativeSpec {
    Named(DerivativeSource),
    Filtered(FilteredDerivative),
}

/// A [`DerivativeSpec`] for every joint, or a table of them by joint name, e.g.
/// `{ panda_joint1 = "difference", panda_joint2 = { type = "filtered", bandwidth = 300.0 } }`.
///
/// A table whose keys are `type` and `bandwidth` is the filtered form for every joint; any
/// other table is by joint name, and a table mixing the two is an error. (A joint named
/// `type` or `bandwidth` therefore cannot be given its own entry.)
#[derive(Clone, Debug, PartialEq)]
pub enum PerJointDerivative {
    All(DerivativeSpec),
    Each(BTreeMap<String, DerivativeSpec>),
}

/// The keys of the filtered form `{ type = "filtered", bandwidth = ω }`.
const FILTERED_KEYS: [&str; 2] = ["type", "bandwidth"];

impl<'de> Deserialize<'de> for PerJointDerivative {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(PerJointDerivativeVisitor)
    }
}

struct PerJointDerivativeVisitor;

impl<'de> serde::de::Visitor<'de> for PerJointDerivativeVisitor {
    type Value = PerJointDerivative;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(
            "a sensor (\"measured\" for sensors.velocity, \"accelerometer\" for sensors.acceleration), \"difference\", { type = \"filtered\", bandwidth = ω } with ω in rad/s, or a table of these by joint name",
        )
    }

    fn visit_str<E: serde::de::Error>(self, name: &str) -> Result<Self::Value, E> {
        use serde::de::IntoDeserializer;
        let source = DerivativeSource::deserialize(name.into_deserializer()).map_err(|_: E| {
            E::custom(format!(
                "`{name}` is no derivative source: must be a sensor (\"measured\" for sensors.velocity, \"accelerometer\" for sensors.acceleration), \"difference\", or {{ type = \"filtered\", bandwidth = ω }} with ω in rad/s"
            ))
        })?;
        Ok(PerJointDerivative::All(DerivativeSpec::Named(source)))
    }

    /// The filtered form (its keys read as TOML, then as the form) or joint entries (each read
    /// where it stands, so an error names its joint); the first key of the other kind ends it.
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        use serde::de::Error as _;
        let mut filtered = toml::Table::new();
        let mut joints = BTreeMap::new();
        while let Some(key) = map.next_key::<String>()? {
            let is_filtered = FILTERED_KEYS.contains(&key.as_str());
            if is_filtered && !joints.is_empty() || !is_filtered && !filtered.is_empty() {
                return Err(A::Error::custom(mixed_derivative_table(
                    &filtered, &joints, &key,
                )));
            }
            if is_filtered {
                filtered.insert(key, map.next_value::<toml::Value>()?);
            } else {
                let spec = map.next_value::<DerivativeSpec>()?;
                joints.insert(key, spec);
            }
        }
        if filtered.is_empty() {
            return Ok(PerJointDerivative::Each(joints));
        }
        toml::Value::Table(filtered)
            .try_into::<FilteredDerivative>()
            .map(|f| PerJointDerivative::All(DerivativeSpec::Filtered(f)))
            .map_err(|e| {
                A::Error::custom(format!(
                    "{}; the filtered form is {{ type = \"filtered\", bandwidth = ω }} with ω in rad/s",
                    e.message()
                ))
            })
    }
}

/// Why a table with both the filtered form's keys and joint names is neither.
fn mixed_derivative_table(
    filtered: &toml::Table,
    joints: &BTreeMap<String, DerivativeSpec>,
    key: &str,
) -> String {
    let (form, joint) = match filtered.keys().next() {
        Some(form) => (form.as_str(), key),
        None => (key, joints.keys().next().map_or("", String::as_str)),
    };
    format!(
        "mixes `{form}` of {{ type = \"filtered\", bandwidth = ω }} (one differentiator for every joint) with the joint name `{joint}`: give either that table, or a table by joint name"
    )
}

impl PerJointDerivative {
    /// The value for every joint, or the table by joint name.
    pub fn values(&self) -> JointValues<'_, DerivativeSpec> {
        match self {
            PerJointDerivative::All(v) => JointValues::All(v),
            PerJointDerivative::Each(t) => JointValues::Each(t),
        }
    }
}

/// The named derivative sources.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DerivativeSource {
    /// A velocity sensor (for `velocity` only).
    Measured,
    /// An accelerometer (for `acceleration` only).
    Accelerometer,
    /// The backward difference `(x_k − x_{k−1})/T`.
    Difference,
}

/// `{ type = "filtered", bandwidth = ω }`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "{ type = \"filtered\", bandwidth = ω }"
)]
pub struct FilteredDerivative {
    #[serde(rename = "type")]
    pub kind: FilteredTag,
    /// ω, rad/s.
    pub bandwidth: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum FilteredTag {
    Filtered,
}

fn default_velocity_sensor() -> PerJointDerivative {
    PerJointDerivative::All(DerivativeSpec::Named(DerivativeSource::Measured))
}

fn default_acceleration_sensor() -> PerJointDerivative {
    PerJointDerivative::All(DerivativeSpec::Named(DerivativeSource::Accelerometer))
}

fn no_noise() -> PerJoint {
    PerJoint::All(0.0)
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            position_noise: no_noise(),
            velocity_noise: no_noise(),
            acceleration_noise: no_noise(),
            actuation_delay: 0,
            seed: 0,
            encoder_resolution: None,
            velocity: default_velocity_sensor(),
            acceleration: default_acceleration_sensor(),
            accelerometer_bias: no_noise(),
            measurement_delay: 0,
        }
    }
}
