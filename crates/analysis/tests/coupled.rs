//! The coupled noise loop of an arm against two independent computations: with a diagonal
//! `M` it is the single-joint loops side by side; with a coupled `M` it is what a brute-force
//! simulation of the same laws, sensors and integrator on `q̈ = M⁻¹τ` makes of white noise.

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};
use tddob_analysis::coupled::CoupledLoop;
use tddob_analysis::single::{ClosedLoop, Integrator, SensorChain, SensorNoise};
use tddob_analysis::LinearPlant;
use tddob_control::{
    AccelerationSource, Compensation, Differentiator, DifferentiatorState, Discretisation,
    JointLaw, JointLawState, JointSample, PdGains, QFilter, Reference,
};

const PERIOD: f64 = 1e-3;

fn law(compensation: Compensation, m_hat: f64) -> JointLaw {
    JointLaw {
        gains: PdGains {
            kp: 400.0,
            kd: 40.0,
        },
        nominal_inertia: m_hat,
        torque_limit: f64::INFINITY,
        compensation,
        switch_on_time: 0.0,
        switch_on_ramp: 0.0,
        wraps_position: false,
    }
}

fn low_pass(bandwidth: f64) -> QFilter {
    QFilter::LowPass {
        order: 1,
        bandwidth,
        discretisation: Discretisation::Exact,
    }
}

/// The TD-DOB with delayed acceleration and a first-order Q: the Panda encoder scene's law.
fn td_delayed(m_hat: f64) -> JointLaw {
    law(
        Compensation::Observer {
            q_filter: low_pass(100.0),
            acceleration: AccelerationSource::DelayedAcceleration,
        },
        m_hat,
    )
}

/// The TD-DOB on an accelerometer.
fn td_measured(m_hat: f64) -> JointLaw {
    law(
        Compensation::Observer {
            q_filter: low_pass(300.0),
            acceleration: AccelerationSource::MeasuredAcceleration,
        },
        m_hat,
    )
}

/// q̇ and q̈ by backward difference of the encoder.
fn encoder() -> SensorChain {
    SensorChain {
        velocity: Some(Differentiator::Difference),
        acceleration: Some(Differentiator::Difference),
        measurement_delay: 0,
    }
}

/// A velocity sensor and an accelerometer, seen one sample late.
fn inertial_sensors() -> SensorChain {
    SensorChain {
        velocity: None,
        acceleration: None,
        measurement_delay: 1,
    }
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn with_a_diagonal_mass_matrix_the_joints_are_their_single_loops() {
    let masses = [2.5, 0.8, 0.05];
    let laws = [
        td_delayed(masses[0]),
        td_measured(1.1 * masses[1]),
        law(Compensation::None, masses[2]),
    ];
    let noise = [
        SensorNoise {
            position: 1e-5,
            velocity: 0.0,
            acceleration: 0.0,
        },
        SensorNoise {
            position: 3e-5,
            velocity: 2e-3,
            acceleration: 0.05,
        },
        SensorNoise {
            position: 2e-5,
            velocity: 1e-3,
            acceleration: 0.0,
        },
    ];
    let chains = [encoder(), inertial_sensors(), inertial_sensors()];
    for (integrator, delay) in [
        (Integrator::SemiImplicitEuler { substeps: 1 }, 0),
        (Integrator::SemiImplicitEuler { substeps: 4 }, 1),
        (Integrator::Exact, 2),
    ] {
        let m = DMatrix::from_diagonal(&DVector::from_row_slice(&masses));
        let coupled = CoupledLoop::new(&m, &laws, PERIOD, delay, integrator, &chains).unwrap();
        let got = coupled.noise_rms(&noise);
        for j in 0..3 {
            let plant = LinearPlant {
                mass: masses[j],
                damping: 0.0,
                stiffness: 0.0,
            };
            let single =
                ClosedLoop::with_sensors(&plant, &laws[j], PERIOD, delay, integrator, &chains[j])
                    .unwrap();
            assert!(single.spectral_radius() < 1.0, "{integrator:?} joint {j}");
            let (torque, error) = single.noise_rms(&noise[j]);
            assert!(torque > 0.0 && error > 0.0);
            assert!(
                relative(got[j].0, torque) < 1e-9 && relative(got[j].1, error) < 1e-9,
                "{integrator:?}, delay {delay}, joint {j}: coupled {:?} vs single \
                 ({torque:e}, {error:e})",
                got[j]
            );
        }
        // The modes of Φ are the single loops' poles.
        assert!(coupled.spectral_radius() < 1.0);
    }
}

/// A Gaussian generator of its own (splitmix64 and Box–Muller), so the test depends on
/// nothing but the laws.
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn sample(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            return 0.0;
        }
        let (a, b) = (self.uniform(), self.uniform());
        sigma * (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// One joint of the brute-force simulation.
struct Joint {
    law: tddob_control::JointModel,
    chain: SensorChain,
    state: JointLawState,
    velocity: DifferentiatorState,
    acceleration: DifferentiatorState,
    /// Samples taken, not yet seen by the law.
    latency: VecDeque<JointSample>,
    /// Torques commanded, not yet applied.
    line: VecDeque<f64>,
}

/// Per joint, the mean square commanded torque of `periods` periods (after a burn-in) of the
/// laws on `q̈ = M⁻¹τ` advanced by semi-implicit Euler in `substeps`, and its standard error
/// from the means of 50 batches.
fn simulate(
    mass: &DMatrix<f64>,
    laws: &[JointLaw],
    chains: &[SensorChain],
    noise: &[SensorNoise],
    delay: usize,
    substeps: usize,
    periods: usize,
) -> Vec<(f64, f64)> {
    let n = laws.len();
    let inverse = mass.clone().try_inverse().unwrap();
    let mut rng = Gaussian(0x5eed);
    let mut joints: Vec<Joint> = laws
        .iter()
        .zip(chains)
        .map(|(l, c)| Joint {
            law: l.discretise(PERIOD).unwrap(),
            chain: *c,
            state: JointLawState::default(),
            velocity: DifferentiatorState::default(),
            acceleration: DifferentiatorState::default(),
            latency: vec![JointSample::default(); c.measurement_delay].into(),
            line: vec![0.0; delay].into(),
        })
        .collect();
    let (mut q, mut v) = (DVector::zeros(n), DVector::zeros(n));
    let mut held = DVector::<f64>::zeros(n);
    let burn_in = 5_000;
    let batches = 50;
    let per_batch = periods / batches;
    let mut sums = vec![vec![0.0; batches]; n];
    let h = PERIOD / substeps as f64;
    for k in 0..burn_in + per_batch * batches {
        let accelerometer = &inverse * &held;
        let mut applied = DVector::zeros(n);
        for (i, j) in joints.iter_mut().enumerate() {
            let s = &noise[i];
            let position = q[i] + rng.sample(s.position);
            let velocity = match j.chain.velocity {
                None => v[i] + rng.sample(s.velocity),
                Some(d) => d.step(&mut j.velocity, position, PERIOD),
            };
            let acceleration = match j.chain.acceleration {
                None => accelerometer[i] + rng.sample(s.acceleration),
                Some(d) => d.step(&mut j.acceleration, velocity, PERIOD),
            };
            j.latency.push_back(JointSample {
                position,
                velocity,
                acceleration,
                external_torque: 0.0,
            });
            let seen = j.latency.pop_front().unwrap();
            let t = k as f64 * PERIOD;
            let command = j
                .law
                .step(&mut j.state, t, &Reference::default(), &seen, 0.0)
                .torque;
            j.line.push_back(command);
            applied[i] = j.line.pop_front().unwrap();
            if k >= burn_in {
                sums[i][(k - burn_in) / per_batch] += command * command / per_batch as f64;
            }
        }
        let acceleration = &inverse * &applied;
        for _ in 0..substeps {
            v += &acceleration * h;
            q += &v * h;
        }
        held = applied;
    }
    sums.iter()
        .map(|b| {
            let mean = b.iter().sum::<f64>() / batches as f64;
            let spread = b.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (batches - 1) as f64;
            (mean, (spread / batches as f64).sqrt())
        })
        .collect()
}

/// The prediction of each joint as a single loop on `1/(M⁻¹)ᵢᵢ` (the coupling left out).
fn isolated(
    mass: &DMatrix<f64>,
    laws: &[JointLaw],
    chains: &[SensorChain],
    noise: &[SensorNoise],
    delay: usize,
    integrator: Integrator,
) -> Vec<f64> {
    let inverse = mass.clone().try_inverse().unwrap();
    (0..laws.len())
        .map(|i| {
            let plant = LinearPlant {
                mass: 1.0 / inverse[(i, i)],
                damping: 0.0,
                stiffness: 0.0,
            };
            ClosedLoop::with_sensors(&plant, &laws[i], PERIOD, delay, integrator, &chains[i])
                .unwrap()
                .noise_rms(&noise[i])
                .0
        })
        .collect()
}

#[test]
fn with_a_coupled_mass_matrix_the_noise_is_what_a_simulation_of_the_laws_makes() {
    // Two joints as the Panda's shoulder and elbow: strongly coupled (M₁₂²/(M₁₁M₂₂) = 0.18),
    // m̂ = diag(M) as `nominal_inertia = "mass-matrix"` (the modes of M⁻¹M̂ at 0.70 and 1.74).
    let mass = DMatrix::from_row_slice(2, 2, &[1.0, 0.3, 0.3, 0.5]);
    let cases = [
        (
            "encoders, TD-DOB delayed, joint 2's encoder ten times noisier",
            [td_delayed(1.0), td_delayed(0.5)],
            [encoder(), encoder()],
            [
                SensorNoise {
                    position: 2e-6,
                    ..Default::default()
                },
                SensorNoise {
                    position: 2e-5,
                    ..Default::default()
                },
            ],
            0,
            1,
            0,
        ),
        (
            "joint 2 on a velocity sensor and an accelerometer, delays",
            [td_delayed(1.0), td_measured(0.5)],
            [encoder(), inertial_sensors()],
            [
                SensorNoise {
                    position: 2e-6,
                    ..Default::default()
                },
                SensorNoise {
                    position: 1e-5,
                    velocity: 1e-3,
                    acceleration: 0.02,
                },
            ],
            1,
            3,
            1,
        ),
    ];
    for (name, laws, chains, noise, delay, substeps, quiet) in cases {
        let integrator = Integrator::SemiImplicitEuler { substeps };
        let coupled = CoupledLoop::new(&mass, &laws, PERIOD, delay, integrator, &chains).unwrap();
        assert!(coupled.spectral_radius() < 1.0, "{name}");
        let predicted = coupled.noise_rms(&noise);
        let simulated = simulate(&mass, &laws, &chains, &noise, delay, substeps, 400_000);
        let naive = isolated(&mass, &laws, &chains, &noise, delay, integrator);
        for j in 0..2 {
            let expected = predicted[j].0.powi(2);
            let (got, standard_error) = simulated[j];
            // The batch means of a 400 000-sample run leave the mean square a standard error
            // of under 1 %; the prediction must sit within 4 of them.
            assert!(
                standard_error < 0.01 * got,
                "{name}, joint {j}: {standard_error:e}"
            );
            assert!(
                (got - expected).abs() < 4.0 * standard_error,
                "{name}, joint {}: simulated {:.4e} N·m vs predicted {:.4e} N·m (±{:.1e})",
                j + 1,
                got.sqrt(),
                expected.sqrt(),
                standard_error / (2.0 * got.sqrt()),
            );
        }
        // And the run tells the coupled loop from the isolated joints: on the quiet joint the
        // other's noise, reaching it through M⁻¹, shows (its mean square 13 % and 4× the isolated joint's).
        let (got, standard_error) = simulated[quiet];
        assert!(
            (naive[quiet].powi(2) - got).abs() > 10.0 * standard_error,
            "{name}, joint {}: simulated {:.4e} N·m, isolated {:.4e} N·m",
            quiet + 1,
            got.sqrt(),
            naive[quiet],
        );
    }
}

#[test]
fn with_one_law_on_every_joint_the_poles_are_those_of_the_modes_of_m_inverse_m_hat() {
    // The same gains, Q and sensors on every joint with m̂ = diag(M): the loop splits into the
    // modes of M⁻¹M̂, each a single joint of unit inertia under m̂ = λ (crate::modes).
    let mass = DMatrix::from_row_slice(3, 3, &[2.0, 0.6, 0.2, 0.6, 1.0, 0.3, 0.2, 0.3, 0.4]);
    let m_hat = [2.0, 1.0, 0.4];
    let laws = m_hat.map(td_delayed);
    let chains = [encoder(); 3];
    let integrator = Integrator::SemiImplicitEuler { substeps: 1 };
    let coupled = CoupledLoop::new(&mass, &laws, PERIOD, 0, integrator, &chains).unwrap();
    let modes = tddob_analysis::modes::modes(&mass, &m_hat).unwrap();
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let mut poles: Vec<f64> = modes
        .iter()
        .flat_map(|m| {
            ClosedLoop::with_sensors(
                &unit,
                &td_delayed(m.lambda),
                PERIOD,
                0,
                integrator,
                &encoder(),
            )
            .unwrap()
            .eigenvalues()
            .into_iter()
            .map(|z| z.norm())
        })
        .collect();
    let mut got: Vec<f64> = coupled.eigenvalues().iter().map(|z| z.norm()).collect();
    // Φ is far from normal (‖Φ‖ ≈ 3e5, the 1/T² of the double difference): the Schur
    // iteration's backward error ε‖Φ‖ moves its poles by up to 3e-7 (those of Φ and Φᵀ differ
    // by as much), the dominant pole, which decides stability, by a few 1e-9. Poles at z = 0
    // (differences, pure delays) are defective and their computed moduli scatter up to 2e-3.
    let radius = poles.iter().fold(0.0, |a: f64, b| a.max(*b));
    assert!((coupled.spectral_radius() - radius).abs() < 1e-8);
    for p in [&mut poles, &mut got] {
        p.retain(|z| *z > 1e-2);
        p.sort_by(f64::total_cmp);
    }
    assert_eq!(got.len(), poles.len(), "{got:?}\n{poles:?}");
    assert!(got.len() >= 6, "{got:?}");
    for (a, b) in got.iter().zip(&poles) {
        assert!((a - b).abs() < 1e-6, "|z| {a} vs {b}");
    }
}

#[test]
fn a_loop_past_its_state_bound_is_refused_before_it_is_built() {
    // 64 joints with 50 samples of actuation delay: some 3500 states, whose covariance would
    // take gigabytes and minutes; the caller falls back on per-joint loops.
    let n = 64;
    let mass = DMatrix::identity(n, n);
    let laws = vec![td_delayed(1.0); n];
    let chains = vec![encoder(); n];
    let integrator = Integrator::SemiImplicitEuler { substeps: 1 };
    let refused = CoupledLoop::new(&mass, &laws, PERIOD, 50, integrator, &chains);
    let Err(e) = refused else {
        panic!("a loop of some 3500 states was built");
    };
    assert!(e.message.contains("more than the 1000"), "{}", e.message);
    // Within the bound it is built (7 joints, as the Panda, at the same delay).
    let seven = DMatrix::identity(7, 7);
    assert!(CoupledLoop::new(&seven, &laws[..7], PERIOD, 50, integrator, &chains[..7]).is_ok());
}
