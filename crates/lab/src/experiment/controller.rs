//! The controller of a scene: m̂ (given or from the URDF's mass matrix), torque limits, and one
//! discretised law per joint.

use tddob_control::{
    AccelerationSource, Compensation, Controller, Discretisation, JointLaw, ParamError, PdGains,
    QFilter,
};
use tddob_sim::Plant;

use crate::error::{Error, Kind, Subject};
use crate::scene::{
    ControllerSpec, DerivedInertia, DiscretisationSpec, LoadedScene, NominalInertia, PerJoint,
    QFilterSpec, Variant,
};

/// m̂ per joint: given, or `α·diag(M(q0))` with `α = 2/(λ_min + λ_max)` of `M⁻¹·diag(M)`, the
/// scale that minimises the spectral radius of `I − M⁻¹M̂`, the per-period contraction of the
/// multi-joint TD-DOB (the paper's `0 < m̂ < 2m` in matrix form; see
/// [`crate::analysis::contraction`]).
/// The norm `‖I − M⁻¹M̂‖ < 1` is sufficient but, for a strongly coupled M, too strict to be met
/// by any diagonal M̂.
pub(super) fn nominal_inertia(
    scene: &LoadedScene,
    joints: &[String],
    plant: &dyn Plant,
) -> Result<Vec<f64>, Error> {
    let field = "controller.nominal_inertia";
    // The URDF's M(q0), for an arm.
    let mass = plant.arm().map(|a| a.nominal_dynamics().0);
    let m_hat = match (&scene.scene.controller.nominal_inertia, &mass) {
        (NominalInertia::Given(v), _) => scene.per_joint(joints, field, v)?,
        (NominalInertia::Derived(DerivedInertia::MassMatrix), Some(m)) => {
            let diagonal: Vec<f64> = m.diagonal().iter().copied().collect();
            let modes = tddob_analysis::modes::modes(m, &diagonal).unwrap_or_default();
            let (Some(low), Some(high)) = (modes.first(), modes.last()) else {
                return Err(scene.error(
                    field,
                    Kind::Inconsistent,
                    "\"mass-matrix\" needs an invertible M(q0); give numbers",
                ));
            };
            let alpha = 2.0 / (low.lambda + high.lambda);
            diagonal.iter().map(|d| alpha * d).collect()
        }
        (NominalInertia::Derived(_), None) => {
            return Err(scene.error(
                field,
                Kind::Inconsistent,
                "\"mass-matrix\" needs a URDF plant with an invertible M(q0); give numbers",
            ))
        }
    };
    let scale = scene.scene.controller.nominal_scale;
    let range = MIN_NOMINAL_INERTIA..=MAX_NOMINAL_INERTIA;
    // The value as given (or derived) first, then times the scale: each names its own field.
    for (joint, m) in joints.iter().zip(&m_hat) {
        let (field, what) = match &scene.scene.controller.nominal_inertia {
            _ if range.contains(m) && range.contains(&(m * scale)) => continue,
            NominalInertia::Given(v) if !range.contains(m) => match v {
                PerJoint::Each(_) => (format!("{field}.{joint}"), format!("m̂ = {m:e}")),
                PerJoint::All(_) => (field.to_string(), format!("m̂ = {m:e}")),
            },
            // The URDF's inertia seen by the joint is itself out of range: give numbers.
            NominalInertia::Derived(_) if !range.contains(m) => (
                field.to_string(),
                format!("m̂ = {m:e} derived from M(q0) (give numbers)"),
            ),
            _ => (
                "controller.nominal_scale".to_string(),
                format!("m̂ = {m:e} × nominal_scale {scale:e}"),
            ),
        };
        return Err(scene
            .error(
                field,
                Kind::OutOfRange,
                outside_nominal_range(&format!("{what} kg·m² (kg) for `{joint}`")),
            )
            .about(Subject::Joint(joint.clone())));
    }
    Ok(m_hat.iter().map(|m| m * scale).collect())
}

/// Smallest m̂ (times `nominal_scale`), kg·m² (kg): a gram at a millimetre is 1e-9 kg·m², and
/// a subnormal m̂ such as 5e-324 has no reciprocal.
pub const MIN_NOMINAL_INERTIA: f64 = 1e-9;
/// Largest m̂ (times `nominal_scale`), kg·m² (kg): a thousand tonnes, far beyond any arm.
pub const MAX_NOMINAL_INERTIA: f64 = 1e9;

/// Why `subject` (an m̂ and where it is) is refused: it is out of
/// [`MIN_NOMINAL_INERTIA`, `MAX_NOMINAL_INERTIA`].
fn outside_nominal_range(subject: &str) -> String {
    format!(
        "{subject} is outside [{MIN_NOMINAL_INERTIA:e}, {MAX_NOMINAL_INERTIA:e}]: past it 1/m̂ or m̂·q̈ leaves the arithmetic's range"
    )
}

/// |τ| limits: the scene's, else the URDF effort limits, else none.
pub(super) fn torque_limits(
    scene: &LoadedScene,
    joints: &[String],
    plant: &dyn Plant,
) -> Result<Vec<f64>, Error> {
    match (&scene.scene.controller.torque_limit, plant.arm()) {
        (Some(l), _) => scene.per_joint(joints, "controller.torque_limit", l),
        (None, Some(arm)) => Ok(arm
            .model
            .dofs()
            .map(|j| j.effort_limit.unwrap_or(f64::INFINITY))
            .collect()),
        (None, None) => Ok(vec![f64::INFINITY; joints.len()]),
    }
}

/// The law's compensation for a variant of the unified structure with Q filter `q_filter`.
pub fn compensation(variant: Variant, q_filter: QFilter) -> Compensation {
    let observer = |acceleration| Compensation::Observer {
        q_filter,
        acceleration,
    };
    match variant {
        Variant::Pd => Compensation::None,
        Variant::InverseModel => observer(AccelerationSource::FilteredVelocity),
        Variant::TdIdeal => observer(AccelerationSource::MeasuredDisturbance),
        Variant::TdDelayed => observer(AccelerationSource::DelayedAcceleration),
        Variant::TdDirect => observer(AccelerationSource::MeasuredAcceleration),
        Variant::TdHighGain => Compensation::HighGain,
        Variant::PdGravity | Variant::ComputedTorque => Compensation::None,
    }
}

/// The control crate's Q filter of a scene's `controller.q_filter`.
pub fn q_filter(spec: &QFilterSpec) -> QFilter {
    match *spec {
        QFilterSpec::Identity => QFilter::Identity,
        QFilterSpec::LowPass {
            order,
            bandwidth,
            discretisation,
        } => QFilter::LowPass {
            order,
            bandwidth,
            discretisation: match discretisation {
                DiscretisationSpec::Exact => Discretisation::Exact,
                DiscretisationSpec::Tustin => Discretisation::Tustin,
            },
        },
    }
}

/// One joint's law of `variant` with Q filter `q_filter`: m̂ = `nominal_inertia`, |τ| ≤
/// `torque_limit`, the compensation switched on at `(time, ramp)` s (the time moved onto the
/// control grid of `period`), the error wrapped on a continuous joint (`wraps`).
#[allow(clippy::too_many_arguments)]
pub fn joint_law(
    variant: Variant,
    q_filter: QFilter,
    gains: PdGains,
    nominal_inertia: f64,
    torque_limit: f64,
    (switch_on_time, switch_on_ramp): (f64, f64),
    wraps: bool,
    period: f64,
) -> JointLaw {
    JointLaw {
        gains,
        nominal_inertia,
        torque_limit,
        compensation: compensation(variant, q_filter),
        switch_on_time: tddob_sim::on_grid(switch_on_time, period),
        switch_on_ramp,
        wraps_position: wraps,
    }
}

/// A controller given by its parameters rather than a scene (what `tddob.Controller(...)` and
/// the C ABI's `tddob_controller_new` take), one value per joint in every slice.
#[derive(Clone, Copy, Debug)]
pub struct LawParameters<'a> {
    pub variant: Variant,
    pub q_filter: QFilter,
    /// K_p, 1/s², and K_d, 1/s.
    pub kp: &'a [f64],
    pub kd: &'a [f64],
    /// m̂, kg·m² (kg).
    pub nominal_inertia: &'a [f64],
    /// |τ| limits, N·m (N); `f64::INFINITY` for none.
    pub torque_limit: &'a [f64],
    /// The joint is continuous: its error wraps to (−π, π].
    pub wraps_position: &'a [bool],
    /// Switch-on time and ramp of the compensation, s.
    pub switch_on: (f64, f64),
    /// T, s.
    pub period: f64,
}

/// Why [`controller_from_parameters`] refused its parameters, for the front end to word.
#[derive(Clone, Debug, PartialEq)]
pub enum LawParameterError {
    /// The slices do not all hold `expected` values (`expected` ≥ 1).
    Lengths { expected: usize },
    /// `pd-gravity` and `computed-torque` need the URDF model of a scene.
    NeedsModel(Variant),
    /// The high-gain form is the TD-DOB with Q = 1.
    HighGainNeedsIdentity,
    /// A Tustin Q's bandwidth past the Nyquist rate π/T.
    BeyondNyquist(crate::scene::check::PastNyquist),
    /// A parameter of joint `joint` out of range, named as a scene names it (`control_period`
    /// for the period).
    Joint { joint: usize, error: ParamError },
}

/// The law of [`LawParameters`], checked as a scene's `[controller]` is: one
/// [`joint_law`] per joint, discretised at the period.
pub fn controller_from_parameters(p: &LawParameters) -> Result<Controller, LawParameterError> {
    let n = p.kp.len();
    let lengths = [
        p.kd.len(),
        p.nominal_inertia.len(),
        p.torque_limit.len(),
        p.wraps_position.len(),
    ];
    if n == 0 || lengths.iter().any(|&l| l != n) {
        return Err(LawParameterError::Lengths { expected: n.max(1) });
    }
    if p.variant.is_model_based() {
        return Err(LawParameterError::NeedsModel(p.variant));
    }
    if let QFilter::LowPass {
        bandwidth,
        discretisation: Discretisation::Tustin,
        ..
    } = p.q_filter
    {
        crate::scene::check::within_nyquist(bandwidth, p.period)
            .map_err(LawParameterError::BeyondNyquist)?;
    }
    if p.variant == Variant::TdHighGain && p.q_filter != QFilter::Identity {
        return Err(LawParameterError::HighGainNeedsIdentity);
    }
    let range = MIN_NOMINAL_INERTIA..=MAX_NOMINAL_INERTIA;
    if let Some((joint, m)) = p
        .nominal_inertia
        .iter()
        .enumerate()
        .find(|(_, m)| !range.contains(*m))
    {
        return Err(LawParameterError::Joint {
            joint,
            error: ParamError::new(
                "nominal_inertia",
                outside_nominal_range(&format!("{m:e} kg·m² (kg)")),
            ),
        });
    }
    let joints = (0..n)
        .map(|i| {
            let gains = PdGains {
                kp: p.kp[i],
                kd: p.kd[i],
            };
            joint_law(
                p.variant,
                p.q_filter,
                gains,
                p.nominal_inertia[i],
                p.torque_limit[i],
                p.switch_on,
                p.wraps_position[i],
                p.period,
            )
            .discretise(p.period)
            .map_err(|error| LawParameterError::Joint { joint: i, error })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Controller { joints })
}

pub(super) fn build_controller(
    scene: &LoadedScene,
    joints: &[String],
    spec: &ControllerSpec,
    m_hat: &[f64],
    limit: &[f64],
    wraps: &[bool],
) -> Result<Controller, Error> {
    let kp = scene.per_joint(joints, "controller.kp", &spec.kp)?;
    let kd = scene.per_joint(joints, "controller.kd", &spec.kd)?;
    if spec.variant == Variant::TdHighGain && spec.q_filter != QFilterSpec::Identity {
        return Err(scene.error(
            "controller.q_filter",
            Kind::Inconsistent,
            "the high-gain form is the TD-DOB with Q = 1; use type = \"identity\"",
        ));
    }
    let q = q_filter(&spec.q_filter);
    let mut models = Vec::with_capacity(joints.len());
    for (i, joint) in joints.iter().enumerate() {
        let law = joint_law(
            spec.variant,
            q,
            PdGains {
                kp: kp[i],
                kd: kd[i],
            },
            m_hat[i],
            limit[i],
            (spec.switch_on_time, spec.switch_on_ramp),
            wraps[i],
            scene.scene.control_period,
        );
        let model = law.discretise(scene.scene.control_period).map_err(|e| {
            let field = if e.parameter == "control_period" {
                e.parameter.to_string()
            } else {
                format!("controller.{} (joint `{joint}`)", e.parameter)
            };
            scene
                .error(field, Kind::OutOfRange, e.message)
                .about(Subject::Joint(joint.to_string()))
        })?;
        models.push(model);
    }
    Ok(Controller { joints: models })
}
