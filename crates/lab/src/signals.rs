//! The one table of per-joint signals: their names, units and meanings, and how each is read
//! from a [`JointRow`]. The CSV header, the Rerun entities, the plot reader and the Python
//! module's trajectory all take their names from here.

use crate::experiment::JointRow;

/// One signal of one joint.
#[derive(Clone, Copy, Debug)]
pub struct Signal {
    /// Column and entity name: `<name>.<joint>` in `trajectory.csv`.
    pub name: &'static str,
    /// SI unit on a revolute joint (a prismatic joint's is in m and N).
    pub unit: &'static str,
    pub meaning: &'static str,
    /// The Rerun group it is recorded under (`/<group>/<joint>/<name>`), if it is recorded.
    pub group: Option<&'static str>,
    /// A column of `trajectory.csv`.
    pub csv: bool,
    pub value: fn(&JointRow) -> f64,
}

/// Every signal, in CSV column order (the recording-only ones last).
pub const SIGNALS: [Signal; 16] = [
    Signal {
        name: "q",
        unit: "rad",
        meaning: "true position at t",
        group: Some("tracking"),
        csv: true,
        value: |r| r.q,
    },
    Signal {
        name: "qd",
        unit: "rad/s",
        meaning: "true velocity at t",
        group: None,
        csv: true,
        value: |r| r.qd,
    },
    Signal {
        name: "qdd",
        unit: "rad/s²",
        meaning: "true mean acceleration over [t, t+T], produced by the torque applied then (tau, or tau of actuation_delay rows before)",
        group: None,
        csv: true,
        value: |r| r.qdd,
    },
    Signal {
        name: "q_meas",
        unit: "rad",
        meaning: "position at t as the controller saw it (encoder, noise, latency)",
        group: None,
        csv: true,
        value: |r| r.q_meas,
    },
    Signal {
        name: "qd_meas",
        unit: "rad/s",
        meaning: "velocity at t as the controller saw it (sensor or differentiated encoder)",
        group: None,
        csv: true,
        value: |r| r.qd_meas,
    },
    Signal {
        name: "qdd_meas",
        unit: "rad/s²",
        meaning:
            "the measurement's acceleration at t (accelerometer or differentiated q̇): td-direct's q̈",
        group: None,
        csv: true,
        value: |r| r.qdd_meas,
    },
    Signal {
        name: "q_ref",
        unit: "rad",
        meaning: "reference position",
        group: Some("tracking"),
        csv: true,
        value: |r| r.q_ref,
    },
    Signal {
        name: "e",
        unit: "rad",
        meaning: "tracking error q_ref − q, wrapped to (−π, π] on a continuous joint",
        group: Some("error"),
        csv: true,
        value: |r| r.e,
    },
    Signal {
        name: "tau",
        unit: "N·m",
        meaning: "torque the law commanded at t, after the limit (applied over [t, t+T], or actuation_delay samples later)",
        group: Some("torque"),
        csv: true,
        value: |r| r.tau,
    },
    Signal {
        name: "d_hat",
        unit: "N·m",
        meaning: "the DOB's estimate d̂ at t",
        group: Some("disturbance"),
        csv: true,
        value: |r| r.d_hat,
    },
    Signal {
        name: "d_lumped",
        unit: "N·m",
        meaning: "τ − m̂·q̈: the lumped disturbance the DOB estimates",
        group: Some("disturbance"),
        csv: true,
        value: |r| r.d_lumped,
    },
    Signal {
        name: "tau_ext",
        unit: "N·m",
        meaning: "true external torque at t",
        group: Some("disturbance"),
        csv: true,
        value: |r| r.tau_ext,
    },
    Signal {
        name: "tau_ext_hat",
        unit: "N·m",
        meaning: "the estimator's τ̂_ext at t",
        group: Some("disturbance"),
        csv: true,
        value: |r| r.tau_ext_hat,
    },
    Signal {
        name: "d_hat_minus_d_lumped",
        unit: "N·m",
        meaning: "the DOB's estimation error",
        group: Some("estimation_error"),
        csv: false,
        value: |r| r.d_hat - r.d_lumped,
    },
    Signal {
        name: "tau_ext_hat_minus_tau_ext",
        unit: "N·m",
        meaning: "the estimator's error",
        group: Some("estimation_error"),
        csv: false,
        value: |r| r.tau_ext_hat - r.tau_ext,
    },
    Signal {
        name: "saturated",
        unit: "1",
        meaning: "1 while the torque is at its limit",
        group: Some("saturation"),
        csv: false,
        value: |r| f64::from(u8::from(r.saturated)),
    },
];

/// The signals of `trajectory.csv`, in column order.
pub fn csv_signals() -> impl Iterator<Item = &'static Signal> {
    SIGNALS.iter().filter(|s| s.csv)
}

/// The signals of the recording, with their group.
pub fn recorded_signals() -> impl Iterator<Item = (&'static str, &'static Signal)> {
    SIGNALS.iter().filter_map(|s| s.group.map(|g| (g, s)))
}
