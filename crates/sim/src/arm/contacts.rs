//! The true external joint torque: contacts mapped to joint space, payload gravity, wrenches
//! and injected profiles.

use nalgebra::Vector3;
use rapier3d_f64::utils::OrthonormalBasis;

use super::{Arm, Contact, Scratch};
use crate::profile::total_torque;

impl Arm {
    /// The true external joint torque at the current state, DOF order: injected profiles,
    /// the payloads (their gravity and inertial reaction), wrench pulses and the contacts of
    /// the last physics step.
    pub fn external_torque(&self) -> Vec<f64> {
        let mut scratch = self.scratch.borrow_mut();
        self.external_torque_into(&mut scratch);
        scratch.external.clone()
    }

    /// [`Arm::external_torque`] into `scratch.external`, allocating nothing.
    pub(super) fn external_torque_into(&self, scratch: &mut Scratch) {
        scratch
            .tau
            .as_mut_slice()
            .copy_from_slice(&self.contact_torque);
        for (i, profile) in self.profiles.iter().enumerate() {
            scratch.tau[i] += total_torque(profile, self.time);
        }
        if self.payloads.iter().any(Option::is_some) {
            let Scratch {
                q,
                qd,
                qdd,
                payload,
                dynamics,
                ..
            } = &mut *scratch;
            self.payload_torque_into(q, qd, qdd, dynamics, payload);
            for (t, p) in scratch.tau.iter_mut().zip(&scratch.payload) {
                *t += p;
            }
        }
        let Scratch {
            jv,
            jw,
            transposed,
            a,
            b,
            tau,
            external,
            ..
        } = scratch;
        for w in self.active_wrenches() {
            let Some(id) = self.link_ids[w.link] else {
                continue;
            };
            self.dof_columns_into(self.multibody().body_jacobian(id), jv, jw);
            transposed.tr_copy_from(jv);
            transposed.mul_to(&w.force, a);
            transposed.tr_copy_from(jw);
            transposed.mul_to(&w.torque, b);
            *a += &*b;
            *tau += &*a;
        }
        external.copy_from_slice(tau.as_slice());
    }

    /// What the carried payloads do to the arm, DOF order, N·m (N): the opposite of the torque
    /// that moves them, `−τ_payload(q, q̇, q̈)` by the recursive Newton–Euler algorithm over the
    /// payloads alone — their weight `Jᵀm·g` less their inertial reaction `Jᵀm·a` and the
    /// rotational term `J_ωᵀ(I·α + ω × I·ω)` — with the mean acceleration of the last physics
    /// step (the acceleration a sensor reads at the sample).
    pub fn payload_torque(&self) -> Vec<f64> {
        let n = self.dofs.len();
        let (mut q, mut qd, mut qdd, mut tau) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.payload_torque_into(&mut q, &mut qd, &mut qdd, &mut self.model.data(), &mut tau);
        tau
    }

    /// [`Arm::payload_torque`] into `tau`, with buffers for q, q̇, q̈ and the model's scratch:
    /// no allocation.
    fn payload_torque_into(
        &self,
        q: &mut [f64],
        qd: &mut [f64],
        qdd: &mut [f64],
        dynamics: &mut tddob_model::DynamicsData,
        tau: &mut [f64],
    ) {
        if self.payloads.iter().all(Option::is_none) {
            tau.fill(0.0);
            return;
        }
        let mb = self.multibody();
        let v = mb.generalized_velocity();
        for (i, d) in self.dofs.iter().enumerate() {
            let coords = mb.link(d.link_id).expect("live link").joint().coords();
            q[i] = coords[if d.prismatic { 0 } else { 3 }];
            qd[i] = v[d.index];
            qdd[i] = (qd[i] - self.previous_velocity[i]) / self.options.dt;
        }
        let gravity = self.root_gravity();
        self.model
            .rnea(dynamics, q, qd, qdd, &gravity, |l| self.payloads[l], tau);
        for t in tau.iter_mut() {
            *t = -*t;
        }
    }

    /// Sum of the contact force magnitudes (normal and friction) of the last physics step, N.
    pub fn contact_force(&self) -> f64 {
        self.contact_force
    }

    /// The pairs of shapes the narrow phase tracks: their bounding boxes overlap, touching or
    /// not. Rapier creates a pair's contact manifolds when it appears (memory a step allocates).
    pub fn contact_pair_count(&self) -> usize {
        self.world.contact_pairs().count()
    }

    /// Contacts of the last physics step on the arm: the normal and the friction impulse of
    /// every solver point, as a mean force over the step.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Reads the contacts of the last physics step from the solver into `out`.
    fn read_contacts(&self, out: &mut Vec<Contact>) {
        out.clear();
        let dt = self.options.dt;
        for pair in self.world.contact_pairs() {
            for m in pair.manifolds() {
                let n = m.data.normal;
                // Rapier 0.36's friction basis for a multibody contact (generic constraint):
                // `t1 = orthonormal_vector(−n)`, `t2 = −n × t1`, fixed by the normal alone.
                let t1 = (-n).orthonormal_vector();
                let t2 = (-n).cross(t1);
                for pt in &m.points {
                    let impulse = pt.data.impulse;
                    let friction = pt.data.tangent_impulse;
                    if impulse == 0.0 && friction.x == 0.0 && friction.y == 0.0 {
                        continue;
                    }
                    // The impulse on body 1: `−n·λ_n + t1·λ_1 + t2·λ_2`; body 2 gets its opposite.
                    let on_body2 = n * impulse - t1 * friction.x - t2 * friction.y;
                    // The manifold normal points from collider 1 to collider 2.
                    let sides = [
                        (m.data.rigid_body1, pt.data.solver_dp1, -1.0),
                        (m.data.rigid_body2, pt.data.solver_dp2, 1.0),
                    ];
                    for (body, dp, sign) in sides {
                        let Some(body) = body else { continue };
                        if let Some(link) = self.bodies.iter().position(|b| *b == body) {
                            let c = self.world.bodies[body].center_of_mass() + dp;
                            let f = on_body2 * (sign / dt);
                            out.push(Contact {
                                link,
                                point: Vector3::new(c.x, c.y, c.z),
                                force: Vector3::new(f.x, f.y, f.z),
                            });
                        }
                    }
                }
            }
        }
    }

    /// Maps the last step's contacts to joint space, `Σ J(p)ᵀ F`.
    pub(super) fn update_contact_torque(&mut self) {
        let mut contacts = std::mem::take(&mut self.contacts);
        self.read_contacts(&mut contacts);
        let mut scratch = self.scratch.borrow_mut();
        let mut total = 0.0;
        scratch.tau.fill(0.0);
        for c in &contacts {
            total += c.force.norm();
            if self.point_jacobian_into(c.link, &c.point, &mut scratch) {
                let Scratch {
                    point,
                    transposed,
                    a,
                    tau,
                    ..
                } = &mut *scratch;
                transposed.tr_copy_from(point);
                transposed.mul_to(&c.force, a);
                *tau += &*a;
            }
        }
        self.contact_torque.copy_from_slice(scratch.tau.as_slice());
        drop(scratch);
        self.contacts = contacts;
        self.contact_force = total;
    }
}
