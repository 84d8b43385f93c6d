//! The paper's Section 3 facts on its four plants, through the runner's experiment loop.

use tddob_control::{Compensation, JointLaw, JointSample, PdGains, Reference};
use tddob_sim::{LinearPlantModel, LinearPlantState, TorqueProfile};
use tddob_tests::run_file;

/// The shipped plant scenes with their (m, b, k).
const PLANTS: [(&str, f64, f64, f64); 4] = [
    ("scenes/paper/plant1-double-integrator.toml", 1.0, 0.0, 0.0),
    ("scenes/paper/plant2-damped.toml", 1.0, 2.0, 10.0),
    ("scenes/paper/plant3-undamped.toml", 1.0, 0.0, 10.0),
    ("scenes/paper/plant4-heavy.toml", 2.0, 2.0, 10.0),
];

/// Gains of the shipped scenes: a double pole at ω = 10 rad/s.
const KP: f64 = 100.0;
const KD: f64 = 20.0;

/// Unit-step response of eq (24) with K_p = ω², K_d = 2ω: `1 − (1 − ωt)·e^{−ωt}`.
fn eq24_step(t: f64) -> f64 {
    let w = KP.sqrt();
    1.0 - (1.0 - w * t) * (-w * t).exp()
}

#[test]
fn compensated_loop_follows_eq_24_whatever_the_plant_and_the_gap_shrinks_with_t() {
    for (scene, ..) in PLANTS {
        for variant in ["td-direct", "td-delayed"] {
            let gap = |period: &str| {
                let (rows, outcome) = run_file(
                    scene,
                    &[
                        &format!("controller.variant={variant}"),
                        "controller.switch_on_time=0",
                        "disturbance=[]",
                        "duration=2",
                        &format!("control_period={period}"),
                    ],
                );
                assert!(outcome.divergence.is_none());
                rows.t
                    .iter()
                    .zip(&rows.joint)
                    .map(|(t, r)| (r.q - eq24_step(*t)).abs())
                    .fold(0.0, f64::max)
            };
            let (coarse, fine) = (gap("0.01"), gap("0.001"));
            // The sampled loop departs from eq (24) by O(T). The largest part is the reference
            // impulse: the velocity jump K_d of eq (24) is spread over one period, a lag of T/2
            // at a speed of at most K_d, so the gap is bounded by K_d·T/2.
            assert!(
                coarse < KD * 0.01 / 2.0,
                "{scene} {variant}: gap {coarse} at T = 0.01"
            );
            assert!(
                fine < KD * 0.001 / 2.0,
                "{scene} {variant}: gap {fine} at T = 0.001"
            );
            assert!(
                fine < coarse / 5.0,
                "{scene} {variant}: gap {fine} at T = 0.001 vs {coarse}"
            );
        }
    }
}

#[test]
fn td_dob_is_stable_below_twice_the_true_inertia_and_diverges_above() {
    // Inner loop τ_k = (1 − m̂/m)·τ_{k−1} + …: its pole 1 − m̂/m leaves the unit circle at
    // m̂ = 2m, whatever T.
    for (scene, m, ..) in PLANTS {
        for variant in ["td-delayed", "td-direct"] {
            let run = |ratio: f64| {
                run_file(
                    scene,
                    &[
                        &format!("controller.variant={variant}"),
                        &format!("controller.nominal_inertia={}", ratio * m),
                        "controller.switch_on_time=0",
                        "control_period=0.001",
                        "duration=3",
                    ],
                )
            };
            let (rows, stable) = run(1.9);
            assert!(stable.divergence.is_none(), "{scene} {variant} at 1.9");
            assert!(
                rows.max_error(2.0, 3.0) < 0.01,
                "{scene} {variant}: {}",
                rows.max_error(2.0, 3.0)
            );
            let (_, unstable) = run(2.1);
            assert!(
                unstable.divergence.is_some(),
                "{scene} {variant} at 2.1 did not diverge"
            );
        }
    }
}

#[test]
fn pd_alone_has_the_static_error_k_over_k_plus_kp_and_the_dob_removes_it() {
    // τ = m̂·ū, so the torque-level stiffness of the PD is m̂·K_p: e_ss = k/(k + m̂·K_p)
    // (k/(K_p + k) with K_p in N/m).
    for (scene, m, _, k) in &PLANTS[1..] {
        let (pd, _) = run_file(scene, &["controller.variant=pd", "disturbance=[]"]);
        let expected = k / (k + m * KP);
        let last = pd.joint.last().unwrap();
        let e = last.q_ref - last.q;
        assert!(
            (e - expected).abs() < 1e-9 * expected,
            "{scene}: {e} vs {expected}"
        );
        let (dob, _) = run_file(scene, &["controller.switch_on_time=0", "disturbance=[]"]);
        let last = dob.joint.last().unwrap();
        assert!(
            (last.q_ref - last.q).abs() < 1e-9,
            "{scene}: {}",
            last.q_ref - last.q
        );
    }
}

#[test]
fn every_td_dob_reduces_the_error_at_least_fifty_times_on_every_plant() {
    for (scene, ..) in PLANTS {
        for variant in ["td-direct", "td-delayed", "td-high-gain", "inverse-model"] {
            let (rows, _) = run_file(scene, &[&format!("controller.variant={variant}")]);
            let (off, on) = (rows.max_error(3.0, 5.0), rows.max_error(7.0, 10.0));
            assert!(
                off > 50.0 * on,
                "{scene} {variant}: {off} with the DOB off, {on} on"
            );
        }
    }
}

#[test]
fn ideal_td_dob_cancels_the_disturbance_but_keeps_the_plant() {
    // Eq (10): Y = G·Ū. The measured disturbance is cancelled; the plant's own k remains, so
    // the error equals that of PD alone without disturbance.
    for (scene, ..) in &PLANTS[1..] {
        let (ideal, _) = run_file(
            scene,
            &["controller.variant=td-ideal", "controller.switch_on_time=0"],
        );
        let (clean, _) = run_file(scene, &["controller.variant=pd", "disturbance=[]"]);
        for (a, b) in ideal.window(1.0, 10.0).zip(clean.window(1.0, 10.0)) {
            // One period of delay on a 0.5 N sine at 0.2 Hz: ≤ 0.5·2π·0.2·0.01 N over k + m̂K_p.
            assert!((a.q - b.q).abs() < 1e-4, "{scene}: {} vs {}", a.q, b.q);
        }
    }
}

#[test]
fn high_gain_form_gives_the_torque_of_the_td_dob_it_simplifies() {
    for (scene, ..) in PLANTS {
        let (dob, _) = run_file(scene, &["controller.variant=td-delayed"]);
        let (high_gain, _) = run_file(scene, &["controller.variant=td-high-gain"]);
        let scale = dob.joint.iter().map(|r| r.tau.abs()).fold(0.0, f64::max);
        for (a, b) in dob.joint.iter().zip(&high_gain.joint) {
            assert!(
                (a.tau - b.tau).abs() <= 1e-9 * scale,
                "{scene}: {} vs {}",
                a.tau,
                b.tau
            );
        }
    }
}

#[test]
fn inverse_model_dob_without_q_is_the_delayed_td_dob() {
    // With Q = 1 the velocity derivative of Fig. 1 is the backward difference, and
    // d̂ = τ_{k−1} − m̂(q̇_k − q̇_{k−1})/T is eq (13): the unified view in discrete time.
    for (scene, ..) in PLANTS {
        let (inverse, _) = run_file(scene, &["controller.variant=inverse-model"]);
        let (delayed, _) = run_file(scene, &["controller.variant=td-delayed"]);
        for (a, b) in inverse.joint.iter().zip(&delayed.joint) {
            assert!(
                (a.tau - b.tau).abs() <= 1e-9 * (1.0 + a.tau.abs()),
                "{scene}"
            );
        }
    }
}

#[test]
fn delayed_estimate_pairs_each_torque_with_the_acceleration_it_produced() {
    // d̂_{k+1} = τ_k − m̂·(q̇_{k+1} − q̇_k)/T is exactly d_lumped of row k.
    let (rows, _) = run_file(PLANTS[1].0, &["controller.variant=td-delayed"]);
    for pair in rows.joint.windows(2) {
        assert!(
            (pair[1].d_hat - pair[0].d_lumped).abs() < 1e-9,
            "{} vs {}",
            pair[1].d_hat,
            pair[0].d_lumped
        );
    }
}

/// A TD-DOB written out by hand on a linear plant, to try pairings and feedbacks the library
/// does not offer: `d̂_k = τ_{k−1} − m̂·a_{k−lag}` with `a_j = (q̇_j − q̇_{j−1})/T`, where the
/// torque fed back is the applied one or, for `windup`, the commanded one.
struct HandTdDob {
    lag: usize,
    windup: bool,
    limit: f64,
}

impl HandTdDob {
    /// Runs a unit step from rest for `duration` s; returns (errors, applied torques).
    fn run(&self, plant: &LinearPlantModel, period: f64, duration: f64) -> (Vec<f64>, Vec<f64>) {
        let m_hat = plant.mass;
        let pd = JointLaw {
            gains: PdGains { kp: KP, kd: KD },
            nominal_inertia: m_hat,
            torque_limit: f64::INFINITY,
            compensation: Compensation::None,
            switch_on_time: 0.0,
            switch_on_ramp: 0.0,
            wraps_position: false,
        }
        .discretise(period)
        .unwrap();
        let mut state = LinearPlantState::default();
        let mut law_state = pd.initial_state(&JointSample::default());
        let mut velocities = vec![0.0; self.lag + 2];
        let (mut fed_back, mut errors, mut torques) = (0.0, Vec::new(), Vec::new());
        let reference = Reference {
            position: 1.0,
            ..Reference::default()
        };
        for k in 0..(duration / period).round() as usize {
            let s = plant.read(&state);
            velocities.rotate_right(1);
            velocities[0] = s.velocity;
            let a = (velocities[self.lag] - velocities[self.lag + 1]) / period;
            let d_hat = if k > self.lag {
                fed_back - m_hat * a
            } else {
                0.0
            };
            let sample = JointSample {
                position: s.position,
                velocity: s.velocity,
                ..JointSample::default()
            };
            let command = pd
                .step(
                    &mut law_state,
                    k as f64 * period,
                    &reference,
                    &sample,
                    d_hat,
                )
                .commanded_torque;
            let applied = command.clamp(-self.limit, self.limit);
            fed_back = if self.windup { command } else { applied };
            plant.step(&mut state, applied, period);
            errors.push(1.0 - state.position);
            torques.push(applied);
        }
        (errors, torques)
    }
}

fn paper_plant(m: f64, b: f64, k: f64) -> LinearPlantModel {
    LinearPlantModel {
        joint: "y".into(),
        mass: m,
        damping: b,
        stiffness: k,
        disturbance: vec![TorqueProfile::Step {
            start: 0.0,
            end: f64::INFINITY,
            value: -1.0,
        }],
    }
}

#[test]
fn pairing_torque_with_the_acceleration_of_the_period_before_destabilises_the_loop() {
    for (scene, m, b, k) in PLANTS {
        let plant = paper_plant(m, b, k);
        let right = HandTdDob {
            lag: 0,
            windup: false,
            limit: f64::INFINITY,
        };
        let (e, _) = right.run(&plant, 0.01, 10.0);
        assert!(
            e.last().unwrap().abs() < 1e-9,
            "{scene}: right pairing ends at {}",
            e.last().unwrap()
        );
        let wrong = HandTdDob { lag: 1, ..right };
        let (e, _) = wrong.run(&plant, 0.01, 10.0);
        let late = e[900..].iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(
            late.is_nan() || late > 1.0,
            "{scene}: mismatched pairing stayed bounded ({late})"
        );
    }
}

#[test]
fn saturated_td_dob_feeds_back_the_applied_torque_and_does_not_wind_up() {
    // The TD-DOB is an integrator (eq 15): fed the commanded torque it winds up while the
    // actuator saturates and overshoots; fed the applied torque it does not.
    let plant = paper_plant(1.0, 0.0, 0.0);
    let limit = 5.0;
    let anti_windup = HandTdDob {
        lag: 0,
        windup: false,
        limit,
    };
    let (e, tau) = anti_windup.run(&plant, 0.01, 10.0);
    assert!(tau.iter().all(|t| t.abs() <= limit));
    let overshoot = -e.iter().copied().fold(0.0, f64::min);
    assert!(
        e.last().unwrap().abs() < 1e-6 && overshoot < 0.05,
        "overshoot {overshoot}"
    );
    let (e_windup, _) = HandTdDob {
        windup: true,
        ..anti_windup
    }
    .run(&plant, 0.01, 10.0);
    let overshoot_windup = -e_windup.iter().copied().fold(0.0, f64::min);
    assert!(
        overshoot_windup > 5.0 * overshoot.max(0.01),
        "windup overshoot {overshoot_windup}"
    );

    // The library's own law under the same limit behaves as the anti-windup loop.
    let (rows, _) = run_file(
        PLANTS[0].0,
        &[
            "controller.variant=td-delayed",
            "controller.switch_on_time=0",
            "controller.torque_limit=5",
        ],
    );
    assert!(rows.joint.iter().all(|r| r.tau.abs() <= limit));
    assert!(rows.joint.iter().any(|r| r.saturated));
    let last = rows.joint.last().unwrap();
    assert!(
        (last.q_ref - last.q).abs() < 1e-3,
        "{}",
        last.q_ref - last.q
    );
}

#[test]
fn dob_switch_on_is_bumpless() {
    // The observer runs in the background before switch-on, so its estimate has no start-up
    // transient; with a ramp the torque moves by at most |d̂|·T/ramp per period more than PD.
    let ramp = 0.2;
    for (scene, ..) in PLANTS {
        let (rows, _) = run_file(
            scene,
            &[
                "controller.variant=td-delayed",
                &format!("controller.switch_on_ramp={ramp}"),
            ],
        );
        let on = rows.t.iter().position(|t| *t >= 5.0).unwrap();
        let estimate_jump = (rows.joint[on].d_hat - rows.joint[on - 1].d_hat).abs();
        assert!(
            estimate_jump < 0.01,
            "{scene}: d̂ jumps by {estimate_jump} at switch-on"
        );
        let step = |r: &[tddob::experiment::JointRow]| {
            r.windows(2)
                .map(|w| (w[1].tau - w[0].tau).abs())
                .fold(0.0, f64::max)
        };
        let before = step(&rows.joint[on - 100..on]);
        let d_max = rows.joint[on..]
            .iter()
            .map(|r| r.d_hat.abs())
            .fold(0.0, f64::max);
        let across = step(&rows.joint[on - 1..on + 30]);
        assert!(
            across <= before + d_max * 0.01 / ramp + 1e-9,
            "{scene}: {across} vs {before}"
        );
    }
}

#[test]
fn a_paper_scene_ending_before_the_figure_starts_is_refused_before_anything_is_written() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("paper-short");
    let _ = std::fs::remove_dir_all(&dir);
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    let text = std::fs::read_to_string(tddob_tests::scene_path(
        "scenes/paper/plant1-double-integrator.toml",
    ))
    .unwrap();
    let short: String = text
        .lines()
        .map(|l| {
            if l.starts_with("duration") {
                "duration = 1.5"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(scenes.join("plant1-double-integrator.toml"), short).unwrap();
    let out = dir.join("out");
    let e = tddob::paper::run(&tddob::paper::PaperOptions {
        scenes,
        out: out.clone(),
        q_bandwidth: 40.0,
        recording: false,
        stop: Default::default(),
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("duration: 1.5 s ends before 2 s"), "{e}");
    assert!(!out.exists(), "nothing written");
}
