//! Reference trajectories sampled at the control period.

use tddob_control::Reference;

use crate::scene::ReferenceSpec;

/// The reference of one joint at time `t` (s), sampled at period `period`.
pub fn reference_at(spec: &ReferenceSpec, t: f64, period: f64) -> Reference {
    match *spec {
        ReferenceSpec::Hold { value } => Reference {
            position: value,
            ..Reference::default()
        },
        ReferenceSpec::Step { time, from, to } => {
            let time = tddob_sim::on_grid(time, period);
            let at = |t: f64| if t >= time { to } else { from };
            let position = at(t);
            Reference {
                position,
                velocity: (position - at(t - period)) / period,
                acceleration: 0.0,
            }
        }
        ReferenceSpec::MinJerk { ref waypoints } => min_jerk(waypoints, t),
        ReferenceSpec::Sine {
            offset,
            amplitude,
            frequency,
            phase,
        } => {
            let w = std::f64::consts::TAU * frequency;
            let angle = w * t + phase;
            Reference {
                position: offset + amplitude * angle.sin(),
                velocity: amplitude * w * angle.cos(),
                acceleration: -amplitude * w * w * angle.sin(),
            }
        }
    }
}

/// The minimum-jerk reference through rest-to-rest waypoints `[time, position]`:
/// `q = q0 + Δ·(10s³ − 15s⁴ + 6s⁵)` with `s = (t − t0)/(t1 − t0)`.
fn min_jerk(waypoints: &[[f64; 2]], t: f64) -> Reference {
    let hold = |q: f64| Reference {
        position: q,
        ..Reference::default()
    };
    let (Some(first), Some(last)) = (waypoints.first(), waypoints.last()) else {
        return Reference::default();
    };
    if t <= first[0] {
        return hold(first[1]);
    }
    let Some(pair) = waypoints.windows(2).find(|w| t < w[1][0]) else {
        return hold(last[1]);
    };
    let ([t0, q0], [t1, q1]) = (pair[0], pair[1]);
    let (h, delta) = (t1 - t0, q1 - q0);
    let s = (t - t0) / h;
    Reference {
        position: q0 + delta * s.powi(3) * (10.0 - 15.0 * s + 6.0 * s * s),
        velocity: delta / h * 30.0 * s * s * (1.0 - s).powi(2),
        acceleration: delta / (h * h) * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    }
}
