//! Inverse dynamics of the URDF model (no physics engine): the recursive Newton–Euler
//! algorithm, `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)`, in the root frame.

use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};

use super::{Inertial, JointKind, JointModel, RobotModel};

/// A spatial vector in Plücker coordinates about the root frame's origin: a motion
/// `(ω, v_O)` or a force `(n_O, f)`. About one common point, subtree sums are plain sums.
type Spatial = (Vector3<f64>, Vector3<f64>);

/// The generalized-momentum quantities of a model at one state, DOF order (SI).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MomentumTerms {
    /// `p = M(q)q̇`, kg·m²/s (kg·m/s).
    pub momentum: Vec<f64>,
    /// `g(q)`, N·m (N).
    pub gravity: Vec<f64>,
    /// `C(q,q̇)ᵀq̇ = ∂T/∂q` (T the kinetic energy), N·m (N): with it `ṗ = τ + τ_ext + Cᵀq̇ − g`.
    pub coriolis_transpose: Vec<f64>,
}

/// The scratch of the rigid-body algorithms, sized once for one model (Pinocchio's `Data`):
/// with it the `*_into` algorithms allocate nothing, so a real-time loop can call them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DynamicsData {
    /// Joints, every parent link placed before its children.
    order: Vec<usize>,
    /// The DOF index of every joint.
    dof_of: Vec<Option<usize>>,
    /// Link frames in the root frame at the last q.
    poses: Vec<Isometry3<f64>>,
    /// Per link: angular velocity, angular acceleration and origin acceleration (RNEA forward),
    /// force and moment (RNEA backward).
    w: Vec<Vector3<f64>>,
    dw: Vec<Vector3<f64>>,
    a: Vec<Vector3<f64>>,
    f: Vec<Vector3<f64>>,
    m: Vec<Vector3<f64>>,
    /// Per link: spatial velocity, subtree momentum and subtree gravity wrench.
    velocity: Vec<Spatial>,
    momentum: Vec<Spatial>,
    weight: Vec<Spatial>,
}

impl DynamicsData {
    /// The link frames of the last algorithm run.
    pub(super) fn into_poses(self) -> Vec<Isometry3<f64>> {
        self.poses
    }
}

/// The DOF index of every joint, `None` for a fixed or locked one.
pub(super) fn dof_indices(model: &RobotModel) -> Vec<Option<usize>> {
    let mut k = 0;
    model
        .joints
        .iter()
        .map(|j| {
            j.is_dof().then(|| {
                k += 1;
                k - 1
            })
        })
        .collect()
}

/// The joint's motion axis `S` in the root frame (zero for a fixed joint).
fn motion_axis(joint: &JointModel, child_pose: &Isometry3<f64>) -> Spatial {
    let axis = child_pose.rotation * joint.axis.into_inner();
    match joint.kind {
        JointKind::Revolute | JointKind::Continuous => {
            (axis, child_pose.translation.vector.cross(&axis))
        }
        JointKind::Prismatic => (Vector3::zeros(), axis),
        _ => (Vector3::zeros(), Vector3::zeros()),
    }
}

/// `force · motion`, W.
fn power(force: &Spatial, motion: &Spatial) -> f64 {
    force.0.dot(&motion.0) + force.1.dot(&motion.1)
}

/// The spatial cross product of two motions, `(ω₁×ω₂, ω₁×v₂ + v₁×ω₂)`.
fn cross_motion(a: &Spatial, b: &Spatial) -> Spatial {
    (a.0.cross(&b.0), a.0.cross(&b.1) + a.1.cross(&b.0))
}

/// Joints in an order where every parent link is placed before its children.
fn topological(model: &RobotModel) -> Vec<usize> {
    let mut placed = vec![false; model.links.len()];
    placed[model.root] = true;
    let mut order = Vec::with_capacity(model.joints.len());
    while order.len() < model.joints.len() {
        let before = order.len();
        for (j, joint) in model.joints.iter().enumerate() {
            if placed[joint.parent] && !placed[joint.child] {
                placed[joint.child] = true;
                order.push(j);
            }
        }
        if order.len() == before {
            break; // the loader guarantees a tree; never loop on anything else
        }
    }
    order
}

impl RobotModel {
    /// The scratch the `*_into` algorithms need for this model.
    pub fn data(&self) -> DynamicsData {
        let n = self.links.len();
        let zero = (Vector3::zeros(), Vector3::zeros());
        DynamicsData {
            order: topological(self),
            dof_of: dof_indices(self),
            poses: vec![Isometry3::identity(); n],
            w: vec![Vector3::zeros(); n],
            dw: vec![Vector3::zeros(); n],
            a: vec![Vector3::zeros(); n],
            f: vec![Vector3::zeros(); n],
            m: vec![Vector3::zeros(); n],
            velocity: vec![zero; n],
            momentum: vec![zero; n],
            weight: vec![zero; n],
        }
    }

    /// Places every link reachable from the root in `data.poses` at the DOF positions `q`
    /// (locked joints at their lock position, a missing q at 0), parents first.
    pub(super) fn place_links(&self, data: &mut DynamicsData, q: &[f64]) {
        data.poses.fill(Isometry3::identity());
        for &index in &data.order {
            let j = &self.joints[index];
            let q = j
                .locked_at
                .or_else(|| data.dof_of[index].and_then(|k| q.get(k).copied()))
                .unwrap_or(0.0);
            data.poses[j.child] = data.poses[j.parent] * j.transform(q);
        }
    }

    /// The joint torques `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)` (DOF order, N·m or N) at positions `q`,
    /// velocities `qd` and accelerations `qdd` (DOF order, SI), with `gravity` (m/s²) given in
    /// the root link's frame. Locked joints are rigid at their lock position.
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vector3<f64>,
    ) -> Vec<f64> {
        self.inverse_dynamics_with(q, qd, qdd, gravity, |l| self.links[l].inertial)
    }

    /// `M(q)` (DOF order) with the link inertials `inertial(link)` in place of the model's,
    /// e.g. a mass-scaled arm carrying a payload: column i is the inverse dynamics of the unit
    /// acceleration of DOF i, at rest and without gravity.
    pub fn mass_matrix_with(
        &self,
        q: &[f64],
        inertial: impl Fn(usize) -> Option<Inertial>,
    ) -> DMatrix<f64> {
        let n = q.len();
        let zero = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        for i in 0..n {
            let mut unit = zero.clone();
            unit[i] = 1.0;
            let column = self.inverse_dynamics_with(q, &zero, &unit, &Vector3::zeros(), &inertial);
            m.set_column(i, &nalgebra::DVector::from_vec(column));
        }
        m
    }

    /// [`RobotModel::inverse_dynamics`] with the link inertials `inertial(link)`.
    pub fn inverse_dynamics_with(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vector3<f64>,
        inertial: impl Fn(usize) -> Option<Inertial>,
    ) -> Vec<f64> {
        let mut tau = vec![0.0; q.len()];
        self.rnea(&mut self.data(), q, qd, qdd, gravity, inertial, &mut tau);
        tau
    }

    /// [`RobotModel::inverse_dynamics`] into `tau` (one per DOF) with the scratch `data` of
    /// [`RobotModel::data`]: no allocation.
    pub fn inverse_dynamics_into(
        &self,
        data: &mut DynamicsData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vector3<f64>,
        tau: &mut [f64],
    ) {
        self.rnea(data, q, qd, qdd, gravity, |l| self.links[l].inertial, tau);
    }

    /// The recursive Newton–Euler algorithm in the root frame: [`RobotModel::inverse_dynamics`]
    /// with the link inertials `inertial(link)` (e.g. a payload's alone), into `tau` (one per
    /// DOF), with the scratch `data` of [`RobotModel::data`]: no allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn rnea(
        &self,
        data: &mut DynamicsData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vector3<f64>,
        inertial: impl Fn(usize) -> Option<Inertial>,
        tau: &mut [f64],
    ) {
        self.place_links(data, q);
        let DynamicsData {
            order,
            dof_of,
            poses,
            w,
            dw,
            a,
            f,
            m,
            ..
        } = data;
        let n = self.links.len();
        // Forward: angular velocity and acceleration, and the acceleration of each link's
        // origin, with gravity folded in as an upward acceleration of the root.
        for v in [&mut *w, &mut *dw, &mut *a] {
            v.fill(Vector3::zeros());
        }
        a[self.root] = -gravity;
        for &j in order.iter() {
            let joint = &self.joints[j];
            let (p, c) = (joint.parent, joint.child);
            let r = poses[c].translation.vector - poses[p].translation.vector;
            let axis = poses[c].rotation * joint.axis.into_inner();
            let (v, acc) = dof_of[j].map_or((0.0, 0.0), |k| (qd[k], qdd[k]));
            let carried = a[p] + dw[p].cross(&r) + w[p].cross(&w[p].cross(&r));
            match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    w[c] = w[p] + axis * v;
                    dw[c] = dw[p] + axis * acc + w[p].cross(&(axis * v));
                    a[c] = carried;
                }
                JointKind::Prismatic => {
                    w[c] = w[p];
                    dw[c] = dw[p];
                    a[c] = carried + w[p].cross(&(axis * v)) * 2.0 + axis * acc;
                }
                _ => {
                    w[c] = w[p];
                    dw[c] = dw[p];
                    a[c] = carried;
                }
            }
        }
        // Backward: the force and moment (about the link origin) each link needs, children first.
        f.fill(Vector3::zeros());
        m.fill(Vector3::zeros());
        for l in 0..n {
            let Some(i) = inertial(l) else { continue };
            let rot = poses[l].rotation.to_rotation_matrix();
            let c = rot * i.com;
            let a_com = a[l] + dw[l].cross(&c) + w[l].cross(&w[l].cross(&c));
            let inertia: Matrix3<f64> = rot.matrix() * i.inertia * rot.matrix().transpose();
            let force = a_com * i.mass;
            f[l] = force;
            m[l] = inertia * dw[l] + w[l].cross(&(inertia * w[l])) + c.cross(&force);
        }
        tau.fill(0.0);
        for &j in order.iter().rev() {
            let joint = &self.joints[j];
            let (p, c) = (joint.parent, joint.child);
            let r = poses[c].translation.vector - poses[p].translation.vector;
            let axis = poses[c].rotation * joint.axis.into_inner();
            if let Some(k) = dof_of[j] {
                tau[k] = match joint.kind {
                    JointKind::Prismatic => axis.dot(&f[c]),
                    _ => axis.dot(&m[c]),
                };
            }
            let (fc, mc) = (f[c], m[c]);
            f[p] += fc;
            m[p] += mc + r.cross(&fc);
        }
    }
}

impl RobotModel {
    /// `p = M(q)q̇`, `g(q)` and `C(q,q̇)ᵀq̇` at positions `q` and velocities `qd` (DOF order),
    /// `gravity` in the root frame: what the generalized-momentum observer needs, in one pass.
    ///
    /// With `S_j` the joint's motion axis and `h`, `w` the spatial momentum and gravity wrench of
    /// the subtree it carries, `p_j = S_j·h`, `g_j = −S_j·w` and, since turning joint j by `δ`
    /// turns its subtree rigidly, `∂T/∂q_j = −h·(S_j × V_parent)`.
    pub fn momentum_terms(&self, q: &[f64], qd: &[f64], gravity: &Vector3<f64>) -> MomentumTerms {
        let dofs = q.len();
        let mut out = MomentumTerms {
            momentum: vec![0.0; dofs],
            gravity: vec![0.0; dofs],
            coriolis_transpose: vec![0.0; dofs],
        };
        self.momentum_terms_into(&mut self.data(), q, qd, gravity, &mut out);
        out
    }

    /// [`RobotModel::momentum_terms`] into `out` (its vectors one per DOF) with the scratch
    /// `data` of [`RobotModel::data`]: no allocation.
    pub fn momentum_terms_into(
        &self,
        data: &mut DynamicsData,
        q: &[f64],
        qd: &[f64],
        gravity: &Vector3<f64>,
        out: &mut MomentumTerms,
    ) {
        self.place_links(data, q);
        let DynamicsData {
            order,
            dof_of,
            poses,
            velocity,
            momentum,
            weight,
            ..
        } = data;
        let zero = (Vector3::zeros(), Vector3::zeros());
        for v in [&mut *velocity, &mut *momentum, &mut *weight] {
            v.fill(zero);
        }
        for &j in order.iter() {
            let joint = &self.joints[j];
            let s = motion_axis(joint, &poses[joint.child]);
            let v = dof_of[j].map_or(0.0, |k| qd[k]);
            let parent = velocity[joint.parent];
            velocity[joint.child] = (parent.0 + s.0 * v, parent.1 + s.1 * v);
        }
        for (l, link) in self.links.iter().enumerate() {
            let Some(i) = link.inertial else { continue };
            let rot = poses[l].rotation.to_rotation_matrix();
            let c = poses[l] * nalgebra::Point3::from(i.com);
            let c = c.coords;
            let inertia: Matrix3<f64> = rot.matrix() * i.inertia * rot.matrix().transpose();
            let (w, v_origin) = velocity[l];
            let linear = (v_origin + w.cross(&c)) * i.mass;
            momentum[l] = (inertia * w + c.cross(&linear), linear);
            let force = gravity * i.mass;
            weight[l] = (c.cross(&force), force);
        }
        for v in [
            &mut out.momentum,
            &mut out.gravity,
            &mut out.coriolis_transpose,
        ] {
            v.fill(0.0);
        }
        // Children first: when joint j is reached its child holds the whole subtree.
        for &j in order.iter().rev() {
            let joint = &self.joints[j];
            let (p, c) = (joint.parent, joint.child);
            if let Some(k) = dof_of[j] {
                let s = motion_axis(joint, &poses[c]);
                out.momentum[k] = power(&momentum[c], &s);
                out.gravity[k] = -power(&weight[c], &s);
                out.coriolis_transpose[k] = -power(&momentum[c], &cross_motion(&s, &velocity[p]));
            }
            let (h, w) = (momentum[c], weight[c]);
            momentum[p] = (momentum[p].0 + h.0, momentum[p].1 + h.1);
            weight[p] = (weight[p].0 + w.0, weight[p].1 + w.1);
        }
    }

    /// The Coriolis matrix `C(q,q̇)` (n×n) of the Christoffel symbols, so `Ṁ − 2C` is
    /// skew-symmetric: `c(v) = C(q,v)v` is a quadratic form in `v` (the RNEA with q̈ = 0, no
    /// gravity), whose symmetric coefficients Γ_ijk are the Christoffel symbols, recovered
    /// exactly by polarisation; `C_ij = Σ_k Γ_ijk q̇_k`. Costs n(n+1)/2 RNEA passes.
    pub fn coriolis_matrix(&self, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
        let n = q.len();
        let zero = vec![0.0; n];
        let none = Vector3::zeros();
        let quadratic = |v: &[f64]| self.inverse_dynamics(q, v, &zero, &none);
        let unit = |j: usize| {
            let mut e = zero.clone();
            e[j] = 1.0;
            e
        };
        let diagonal: Vec<Vec<f64>> = (0..n).map(|j| quadratic(&unit(j))).collect();
        let mut c = DMatrix::zeros(n, n);
        for j in 0..n {
            for k in j..n {
                let gamma: Vec<f64> = if j == k {
                    diagonal[j].clone()
                } else {
                    let mut e = unit(j);
                    e[k] = 1.0;
                    let both = quadratic(&e);
                    (0..n)
                        .map(|i| 0.5 * (both[i] - diagonal[j][i] - diagonal[k][i]))
                        .collect()
                };
                for i in 0..n {
                    c[(i, j)] += gamma[i] * qd[k];
                    if j != k {
                        c[(i, k)] += gamma[i] * qd[j];
                    }
                }
            }
        }
        c
    }
}

impl RobotModel {
    /// The wrench on link `link` (force, N, and moment about the link origin, N·m, root frame)
    /// that best explains the joint torques `tau` (DOF order) at positions `q`, and that origin
    /// (m, root frame): the damped
    /// least squares `W = (J Jᵀ + λ²I)⁻¹ J τ` of `Jᵀ W = τ`, J the link's 6×n Jacobian.
    /// λ (`damping`, in the units of τ) only matters near a singularity; a wrench that acts
    /// on a link further out (e.g. a finger fixed to the hand) is the same wrench.
    pub fn estimate_wrench(
        &self,
        q: &[f64],
        link: usize,
        tau: &[f64],
        damping: f64,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        self.estimate_wrench_into(&mut self.data(), q, link, tau, damping)
    }

    /// [`RobotModel::estimate_wrench`] with the scratch `data` of [`RobotModel::data`]: no
    /// allocation.
    pub fn estimate_wrench_into(
        &self,
        data: &mut DynamicsData,
        q: &[f64],
        link: usize,
        tau: &[f64],
        damping: f64,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        self.place_links(data, q);
        let (poses, dof_of) = (&data.poses, &data.dof_of);
        // Jᵀ W = τ with the columns S_j (about the root origin) of the joints between the root
        // and `link`: the normal equations (Σ S_j S_jᵀ + λ²I) W = Σ S_j τ_j, 6×6 and SPD.
        let mut normal = nalgebra::Matrix6::identity() * (damping * damping);
        let mut rhs = nalgebra::Vector6::zeros();
        let mut at = link;
        while at != self.root {
            let Some(j) = self.joints.iter().position(|j| j.child == at) else {
                break;
            };
            let joint = &self.joints[j];
            if let Some(k) = dof_of[j] {
                let (w, v) = motion_axis(joint, &poses[joint.child]);
                let s = nalgebra::Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
                normal += s * s.transpose();
                rhs += s * tau[k];
            }
            at = joint.parent;
        }
        let w = match normal.cholesky() {
            Some(c) => c.solve(&rhs),
            // Only without damping at a singular configuration: the least-squares solution is
            // not unique there; report none rather than an arbitrary one.
            None => nalgebra::Vector6::zeros(),
        };
        // (n_O, f) about the root origin → moment about the link origin o: n_o = n_O − o × f.
        let (moment, force) = (
            Vector3::new(w[0], w[1], w[2]),
            Vector3::new(w[3], w[4], w[5]),
        );
        let origin = poses[link].translation.vector;
        (force, moment - origin.cross(&force), origin)
    }
}
