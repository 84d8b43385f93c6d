//! Values of a scene that contradict each other, refused instead of resolved silently: a run
//! that is no whole number of control periods, an event that switches between control samples
//! (the outputs hold one row per sample, so what acted between two rows could not be
//! recorded), a joint both locked and given an initial position.

use super::{DisturbanceSpec, LoadedScene, PlantSpec};
use crate::error::{Error, Kind, Subject};

/// Relative slack on `duration / control_period` being a whole number (the quotient of two
/// decimal literals such as `1.0 / 0.001` is exact only to a few ulps).
pub const WHOLE_PERIODS_SLACK: f64 = 1e-9;

/// Slack on an event time being a control sample, in control periods: the slack with which
/// the plants put an event on their grid ([`tddob_sim::on_grid`]).
pub const EVENT_GRID_SLACK: f64 = 1e-6;

/// The two control samples around `t` (s) on the grid of `period` (s), when `t` is none.
pub fn between_samples(t: f64, period: f64) -> Option<(f64, f64)> {
    let k = t / period;
    if !t.is_finite() || (k - k.round()).abs() < EVENT_GRID_SLACK {
        return None;
    }
    Some((k.floor() * period, k.ceil() * period))
}

/// A time (s) to the nanosecond, without the binary noise of `k·T` (`1.501`, not
/// `1.5010000000000001`).
fn seconds(t: f64) -> String {
    let text = format!("{t:.9}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `duration` is a whole number of `control_period`s.
pub(super) fn whole_periods(scene: &LoadedScene) -> Result<(), Error> {
    let s = &scene.scene;
    let periods = s.duration / s.control_period;
    if (periods - periods.round()).abs() > WHOLE_PERIODS_SLACK * periods.max(1.0) {
        let below = periods.floor() * s.control_period;
        return Err(scene.error(
            "duration",
            Kind::Inconsistent,
            format!(
                "{} s is not a whole number of control_period = {} s ({periods:.6} periods): the run would end at {} s or {} s; make duration a multiple of control_period",
                s.duration,
                s.control_period,
                seconds(below),
                seconds(below + s.control_period)
            ),
        ));
    }
    Ok(())
}

/// Every time at which something switches (a step's start and end, a sine's start, a
/// wrench's, a payload's attach and detach, the compensation's switch-on) is a control sample.
pub(super) fn events_on_samples(scene: &LoadedScene) -> Result<(), Error> {
    let s = &scene.scene;
    let mut events: Vec<(String, f64)> = vec![(
        "controller.switch_on_time".to_string(),
        s.controller.switch_on_time,
    )];
    for (i, d) in s.disturbance.iter().enumerate() {
        match d {
            DisturbanceSpec::Step { start, end, .. } => {
                events.push((format!("disturbance[{i}].start"), *start));
                events.push((format!("disturbance[{i}].end"), *end));
            }
            DisturbanceSpec::Sine { start, .. } => {
                events.push((format!("disturbance[{i}].start"), *start));
            }
        }
    }
    for (i, w) in s.wrench.iter().enumerate() {
        events.push((format!("wrench[{i}].start"), w.start));
        events.push((format!("wrench[{i}].end"), w.end));
    }
    for (i, p) in s.payload.iter().enumerate() {
        events.push((format!("payload[{i}].attach"), p.attach));
        events.push((format!("payload[{i}].detach"), p.detach));
    }
    for (field, t) in events {
        if let Some((before, after)) = between_samples(t, s.control_period) {
            let (before, after) = (seconds(before), seconds(after));
            return Err(scene.error(
                field,
                Kind::Inconsistent,
                format!(
                    "{t} s lies between the control samples {before} s and {after} s (control_period = {} s): the outputs record one value per sample, so an event must switch on one; use {before} or {after}",
                    s.control_period
                ),
            ));
        }
    }
    Ok(())
}

/// No joint is both locked and given an initial position: a locked joint stays where it is
/// locked, and which of the two was meant cannot be known.
pub(super) fn locked_or_started(scene: &LoadedScene) -> Result<(), Error> {
    let PlantSpec::Urdf(spec) = &scene.scene.plant else {
        return Ok(());
    };
    for (joint, start) in &spec.initial_position {
        if let Some(lock) = spec.locked_joints.get(joint) {
            return Err(scene
                .error(
                    format!("plant.initial_position.{joint}"),
                    Kind::Inconsistent,
                    format!(
                        "`{joint}` is also in plant.locked_joints (held at {lock}), and a locked joint does not move from where it is locked; give it one of initial_position = {start} or locked_joints = {lock}"
                    ),
                )
                .about(Subject::Joint(joint.clone())));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{between_samples, seconds};

    #[test]
    fn an_event_is_on_the_grid_to_a_millionth_of_a_period() {
        assert_eq!(between_samples(2.0, 0.001), None);
        // 2000 × 0.001 summed is 1.99999999999989: still the sample 2.0 s.
        assert_eq!(between_samples(1.999_999_999_999_89, 0.001), None);
        assert_eq!(between_samples(f64::INFINITY, 0.001), None);
        let (a, b) = between_samples(1.0004, 0.01).unwrap();
        assert_eq!(
            (seconds(a), seconds(b)),
            ("1".to_string(), "1.01".to_string())
        );
        let (a, b) = between_samples(1.5008, 0.001).unwrap();
        assert_eq!(
            (seconds(a), seconds(b)),
            ("1.5".to_string(), "1.501".to_string())
        );
    }
}
