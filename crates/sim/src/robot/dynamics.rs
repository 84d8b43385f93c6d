//! Inverse dynamics of the URDF model (no physics engine): the recursive Newton–Euler
//! algorithm, `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)`, in the root frame.

use nalgebra::{Matrix3, Vector3};

use super::{JointKind, RobotModel};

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
        let poses = self.forward_kinematics(q);
        let n = self.links.len();
        let dof_of: Vec<Option<usize>> = {
            let mut k = 0;
            self.joints
                .iter()
                .map(|j| {
                    j.is_dof().then(|| {
                        k += 1;
                        k - 1
                    })
                })
                .collect()
        };
        // Forward: angular velocity and acceleration, and the acceleration of each link's
        // origin, with gravity folded in as an upward acceleration of the root.
        let (mut w, mut dw, mut a) = (
            vec![Vector3::zeros(); n],
            vec![Vector3::zeros(); n],
            vec![Vector3::zeros(); n],
        );
        a[self.root] = -gravity;
        let order = topological(self);
        for &j in &order {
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
                JointKind::Fixed => {
                    w[c] = w[p];
                    dw[c] = dw[p];
                    a[c] = carried;
                }
            }
        }
        // Backward: the force and moment (about the link origin) each link needs, children first.
        let mut f = vec![Vector3::zeros(); n];
        let mut m = vec![Vector3::zeros(); n];
        for (l, link) in self.links.iter().enumerate() {
            let Some(i) = link.inertial else { continue };
            let rot = poses[l].rotation.to_rotation_matrix();
            let c = rot * i.com;
            let a_com = a[l] + dw[l].cross(&c) + w[l].cross(&w[l].cross(&c));
            let inertia: Matrix3<f64> = rot.matrix() * i.inertia * rot.matrix().transpose();
            let force = a_com * i.mass;
            f[l] = force;
            m[l] = inertia * dw[l] + w[l].cross(&(inertia * w[l])) + c.cross(&force);
        }
        let mut tau = vec![0.0; q.len()];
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
        tau
    }
}
