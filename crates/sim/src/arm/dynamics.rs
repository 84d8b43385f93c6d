//! Dynamics queries from Rapier's body Jacobians: `M(q)`, `g(q)` of the simulated arm and of
//! the nominal model, point Jacobians, energy.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{Arm, Scratch};
use tddob_model::Inertial;

/// Inertial of two bodies rigidly joined, about their common centre of mass.
pub fn combine(a: &Inertial, b: &Inertial) -> Inertial {
    let mass = a.mass + b.mass;
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let shifted = |i: &Inertial| {
        let d = i.com - com;
        i.inertia + i.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
    };
    Inertial {
        mass,
        com,
        inertia: shifted(a) + shifted(b),
    }
}

/// A link inertial with mass and inertia multiplied by `scale`.
pub(super) fn scaled(inertial: Option<Inertial>, scale: f64) -> Option<Inertial> {
    inertial.map(|i| Inertial {
        mass: i.mass * scale,
        inertia: i.inertia * scale,
        ..i
    })
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl Arm {
    /// Linear Jacobian (3×n, DOF columns) of a world point fixed to model link `link`.
    pub fn point_jacobian(&self, link: usize, point: &Vector3<f64>) -> Option<DMatrix<f64>> {
        let mut scratch = Scratch::new(&self.model, self.dofs.len());
        self.point_jacobian_into(link, point, &mut scratch)
            .then_some(scratch.point)
    }

    /// [`Arm::point_jacobian`] into `scratch.point` (with `jv`, `jw`, `rotated`); false for
    /// a link outside the multibody.
    pub(super) fn point_jacobian_into(
        &self,
        link: usize,
        point: &Vector3<f64>,
        scratch: &mut Scratch,
    ) -> bool {
        let Some(id) = self.link_ids[link] else {
            return false;
        };
        let Scratch {
            jv,
            jw,
            rotated,
            point: out,
            ..
        } = scratch;
        self.dof_columns_into(self.multibody().body_jacobian(id), jv, jw);
        let c = self.world.bodies[self.bodies[link]].center_of_mass();
        let r = point - Vector3::new(c.x, c.y, c.z);
        // A dynamic 3×3, as the product always had: the same kernel, the same round-off.
        let rotate = nalgebra::Matrix3::from(skew(&r));
        let rotate = nalgebra::DMatrixView::from_slice(rotate.as_slice(), 3, 3);
        rotate.mul_to(jw, rotated);
        out.copy_from(jv);
        *out -= &*rotated;
        true
    }

    /// A link's mass properties as simulated: the URDF inertial times `mass_scale`, plus the
    /// payload it carries.
    pub(super) fn simulated_inertial(&self, link: usize) -> Option<Inertial> {
        let own = scaled(self.model.links[link].inertial, self.options.mass_scale);
        match (own, self.payloads[link]) {
            (Some(a), Some(b)) => Some(combine(&a, &b)),
            (a, b) => a.or(b),
        }
    }

    /// The 6×n Jacobian of model link `link` at the current state, DOF columns: the linear
    /// velocity of the link origin (rows 0–2) and the angular velocity (rows 3–5), world frame.
    /// Its transpose maps a wrench at the link origin (force; moment) to joint torques.
    pub fn link_jacobian(&self, link: usize) -> Option<DMatrix<f64>> {
        let id = self.link_ids[link]?;
        let origin = self.link_poses()[link].translation.vector;
        let jv = self.point_jacobian(link, &origin)?;
        let (_, jw) = self.dof_columns(self.multibody().body_jacobian(id));
        let n = self.dofs.len();
        let mut j = DMatrix::zeros(6, n);
        j.view_mut((0, 0), (3, n)).copy_from(&jv);
        j.view_mut((3, 0), (3, n)).copy_from(&jw);
        Some(j)
    }

    /// `M(q) = Σ m·J_vᵀJ_v + J_ωᵀ·I·J_ω` and `g(q) = −Σ m·J_vᵀ·g` at the current state, from
    /// Rapier's body Jacobians and the given link inertials.
    pub(super) fn dynamics_with(
        &self,
        inertial: impl Fn(usize) -> Option<Inertial>,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.dofs.len();
        let (mut m, mut g) = (DMatrix::zeros(n, n), DVector::zeros(n));
        let poses = self.link_poses();
        let mb = self.multibody();
        for (link, pose) in poses.iter().enumerate() {
            let (Some(i), Some(id)) = (inertial(link), self.link_ids[link]) else {
                continue;
            };
            let com = pose * nalgebra::Point3::from(i.com);
            let Some(jv) = self.point_jacobian(link, &com.coords) else {
                continue;
            };
            let (_, jw) = self.dof_columns(mb.body_jacobian(id));
            let r = pose.rotation.to_rotation_matrix();
            let inertia = r.matrix() * i.inertia * r.matrix().transpose();
            m += i.mass * jv.transpose() * &jv + jw.transpose() * inertia * &jw;
            g -= jv.transpose() * (self.options.gravity * i.mass);
        }
        (m, g)
    }

    /// The joint-space mass matrix `M(q)` of the arm as simulated (mass scale and payloads
    /// included). Rapier's own LU is of its augmented mass (M + dt·damping + armature).
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        self.dynamics_with(|l| self.simulated_inertial(l)).0
    }

    /// `M(q)` of the arm as simulated with `extra` (link, inertial in the link frame) carried
    /// on top: what a payload about to attach will make of it.
    pub fn mass_matrix_with(&self, extra: &[(usize, Inertial)]) -> DMatrix<f64> {
        self.dynamics_with(|l| {
            extra
                .iter()
                .filter(|(link, _)| *link == l)
                .fold(self.simulated_inertial(l), |acc, (_, p)| {
                    Some(acc.map_or(*p, |a| combine(&a, p)))
                })
        })
        .0
    }

    /// The joint torques `g(q)` that hold the simulated arm still against gravity, N·m (N).
    pub fn gravity_torque(&self) -> DVector<f64> {
        self.dynamics_with(|l| self.simulated_inertial(l)).1
    }

    /// `M(q)` and `g(q)` of the URDF model alone, what a model-based controller knows: no
    /// mass scale, no payload.
    pub fn nominal_dynamics(&self) -> (DMatrix<f64>, DVector<f64>) {
        self.dynamics_with(|l| self.model.links[l].inertial)
    }

    /// `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)` of the URDF model alone (what a model-based controller
    /// knows) at the arm's current positions, for velocities `qd` and accelerations `qdd`
    /// (DOF order): the recursive Newton–Euler algorithm, gravity turned into the root's frame.
    pub fn nominal_inverse_dynamics(&self, qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        self.nominal_inverse_dynamics_at(&self.positions(), qd, qdd)
    }

    /// [`Arm::nominal_inverse_dynamics`] at positions `q` (e.g. as measured).
    pub fn nominal_inverse_dynamics_at(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        self.model
            .inverse_dynamics(q, qd, qdd, &self.root_gravity())
    }

    /// Gravity in the root link's frame, m/s².
    pub(super) fn root_gravity(&self) -> Vector3<f64> {
        self.options.base_pose.rotation.inverse() * self.options.gravity
    }

    /// The wrench on `link` that explains the joint torques `tau` at positions `q` (see
    /// [`tddob_model::RobotModel::estimate_wrench`]), in the world frame: force, N, moment about
    /// the link origin, N·m, and that origin, m.
    pub fn estimate_wrench(
        &self,
        q: &[f64],
        link: usize,
        tau: &[f64],
        damping: f64,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (force, moment, at) = self.model.estimate_wrench(q, link, tau, damping);
        let base = &self.options.base_pose;
        let origin = (base * nalgebra::Point3::from(at)).coords;
        (base.rotation * force, base.rotation * moment, origin)
    }

    /// The true external wrench on the arm over the last physics step, about `point` (world,
    /// m): the contacts and the wrench pulses that acted during it; total force, N, and
    /// moment, N·m.
    pub fn external_wrench(&self, point: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let contacts = self
            .contacts()
            .iter()
            .fold((Vector3::zeros(), Vector3::zeros()), |(f, m), c| {
                (f + c.force, m + (c.point - point).cross(&c.force))
            });
        self.last_step_wrenches().fold(contacts, |(f, m), (at, w)| {
            (f + w.force, m + w.torque + (at - point).cross(&w.force))
        })
    }

    /// True when an external force acted on the arm over the last physics step: a contact or
    /// a wrench pulse.
    pub fn external_force_acted(&self) -> bool {
        self.contact_force() > 0.0
            || self
                .last_step_wrenches()
                .any(|(_, w)| w.force != Vector3::zeros() || w.torque != Vector3::zeros())
    }

    /// The wrench pulses of the last physics step, each with the world COM it acts at.
    fn last_step_wrenches(&self) -> impl Iterator<Item = (Vector3<f64>, &super::WrenchPulse)> {
        let t = crate::on_grid(self.time - self.options.dt, self.options.dt);
        self.wrenches
            .iter()
            .filter(move |w| t >= w.start && t < w.end)
            .map(|w| {
                let c = self.world.bodies[self.bodies[w.link]].center_of_mass();
                (Vector3::new(c.x, c.y, c.z), w)
            })
    }

    /// `M(q)q̇`, `g(q)` and `C(q,q̇)ᵀq̇` of the URDF model alone at positions `q` and velocities
    /// `qd` (DOF order, as measured): what a generalized-momentum observer knows.
    pub fn nominal_momentum_terms(&self, q: &[f64], qd: &[f64]) -> tddob_model::MomentumTerms {
        self.model.momentum_terms(q, qd, &self.root_gravity())
    }

    /// Linear and angular Jacobian rows restricted to the DOF columns (3×n each).
    pub(super) fn dof_columns(
        &self,
        jac: &nalgebra::OMatrix<f64, nalgebra::U6, nalgebra::Dyn>,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.dofs.len();
        let mut jv = DMatrix::zeros(3, n);
        let mut jw = DMatrix::zeros(3, n);
        self.dof_columns_into(jac, &mut jv, &mut jw);
        (jv, jw)
    }

    /// [`Arm::dof_columns`] into `jv` and `jw` (3×n each).
    pub(super) fn dof_columns_into(
        &self,
        jac: &nalgebra::OMatrix<f64, nalgebra::U6, nalgebra::Dyn>,
        jv: &mut DMatrix<f64>,
        jw: &mut DMatrix<f64>,
    ) {
        for (c, d) in self.dofs.iter().enumerate() {
            for r in 0..3 {
                jv[(r, c)] = jac[(r, d.index)];
                jw[(r, c)] = jac[(r + 3, d.index)];
            }
        }
    }

    /// Rapier's free acceleration of the last substep (before constraints), DOF order. It is
    /// that of Rapier's implicit joint damping too, `(M + dt·D)⁻¹(τ − C q̇ − g − D q̇)` with D
    /// the URDF's `<dynamics damping>`: with damping it is not `M⁻¹(τ − C q̇ − g)`.
    pub fn free_acceleration(&self) -> Vec<f64> {
        let a = self.multibody().generalized_acceleration();
        self.dofs.iter().map(|d| a[d.index]).collect()
    }

    /// Kinetic plus gravitational potential energy, J.
    pub fn energy(&self) -> f64 {
        let qd = DVector::from_vec(self.velocities());
        let kinetic = 0.5 * (qd.transpose() * self.mass_matrix() * &qd)[(0, 0)];
        let g = &self.options.gravity;
        let potential: f64 = self
            .bodies
            .iter()
            .map(|h| {
                let b = &self.world.bodies[*h];
                let props = &b.mass_properties().local_mprops;
                if props.inv_mass == 0.0 {
                    return 0.0;
                }
                let c = b.center_of_mass();
                -(c.x * g.x + c.y * g.y + c.z * g.z) / props.inv_mass
            })
            .sum();
        kinetic + potential
    }
}
