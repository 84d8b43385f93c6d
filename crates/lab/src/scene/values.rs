//! The forms of value several sections share: a per-joint field (one value for every joint, or
//! a table by joint name), the spelling of a unit variant, and the serde defaults used in more
//! than one section.

use std::collections::BTreeMap;

use serde::Deserialize;

/// A number for every joint, or a table of numbers by joint name.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "must be a number, or a table of numbers by joint name"
)]
pub enum PerJoint {
    All(f64),
    Each(BTreeMap<String, f64>),
}

impl PerJoint {
    /// The number for every joint, or the table by joint name.
    pub fn values(&self) -> JointValues<'_, f64> {
        match self {
            PerJoint::All(v) => JointValues::All(v),
            PerJoint::Each(t) => JointValues::Each(t),
        }
    }
}

/// A per-joint field as read: one value for every joint, or a table by joint name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointValues<'a, T> {
    All(&'a T),
    Each(&'a BTreeMap<String, T>),
}

/// The name serde reads and writes for a unit variant (e.g. `"td-delayed"`), so that scene
/// files, outputs and messages spell it one way.
pub fn serde_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}

pub(super) fn default_one() -> f64 {
    1.0
}
