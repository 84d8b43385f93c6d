//! The stable intervals of a family of loops: the runs of a scale (multiplying m̂) over which
//! the loop built at that scale is stable, or any predicate of the scale holds, searched on a
//! log grid from 1e-3 to 1e2 and refined by bisection.

use crate::single::ClosedLoop;

/// The interval of `scale` (multiplying m̂) over which the loop's spectral radius stays below
/// 1 (see [`interval_of`]); `build` makes the loop for a scale.
pub fn stable_interval(build: impl Fn(f64) -> Option<ClosedLoop>, around: f64) -> Option<[f64; 2]> {
    interval_of(
        |s| build(s).is_some_and(|l| l.spectral_radius() < 1.0),
        around,
    )
}

/// Every run of scales where the loop built at that scale is stable (see [`intervals_of`]).
pub fn stable_intervals(build: impl Fn(f64) -> Option<ClosedLoop>) -> Vec<[f64; 2]> {
    intervals_of(|s| build(s).is_some_and(|l| l.spectral_radius() < 1.0))
}

/// The log grid of scales the intervals are searched on.
fn scale_grid() -> Vec<f64> {
    crate::log_grid(1e-3, 1e2, 251)
}

/// The runs `(first, last)` of consecutive grid points where `flags` holds.
fn runs(flags: &[bool]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for (i, &f) in flags.iter().enumerate() {
        match out.last_mut() {
            Some((_, last)) if f && *last + 1 == i => *last = i,
            _ if f => out.push((i, i)),
            _ => {}
        }
    }
    out
}

/// A run of grid points `(lo, hi)` as an interval, its ends refined by bisection to 1e-6
/// relative (an end at the grid's edge is left there).
fn refine(stable: &impl Fn(f64) -> bool, grid: &[f64], (lo, hi): (usize, usize)) -> [f64; 2] {
    let edge = |inside: f64, outside: f64| {
        let (mut a, mut b) = (inside, outside);
        while (b - a).abs() > 1e-6 * a.abs() {
            let mid = 0.5 * (a + b);
            if stable(mid) {
                a = mid;
            } else {
                b = mid;
            }
        }
        a
    };
    let low = if lo == 0 {
        grid[0]
    } else {
        edge(grid[lo], grid[lo - 1])
    };
    let high = if hi + 1 == grid.len() {
        grid[hi]
    } else {
        edge(grid[hi], grid[hi + 1])
    };
    [low, high]
}

/// Every run of scales where `stable` holds, on a log grid from 1e-3 to 1e2, ascending, each
/// refined as in [`interval_of`]. A stable stretch narrower than the grid's step (4.7 %) can
/// be missed.
pub fn intervals_of(stable: impl Fn(f64) -> bool) -> Vec<[f64; 2]> {
    let grid = scale_grid();
    let flags: Vec<bool> = grid.iter().map(|s| stable(*s)).collect();
    runs(&flags)
        .into_iter()
        .map(|run| refine(&stable, &grid, run))
        .collect()
}

/// The run of scales where `stable` holds, on a log grid from 1e-3 to 1e2, nearest `around`,
/// its ends refined by bisection to 1e-6 relative (an end at the grid's edge is left there);
/// `None` when no scale on the grid is stable.
pub fn interval_of(stable: impl Fn(f64) -> bool, around: f64) -> Option<[f64; 2]> {
    let grid = scale_grid();
    let flags: Vec<bool> = grid.iter().map(|s| stable(*s)).collect();
    let distance = |s: f64| (s.ln() - around.ln()).abs();
    let start = (0..grid.len())
        .filter(|&i| flags[i])
        .min_by(|&a, &b| distance(grid[a]).total_cmp(&distance(grid[b])))?;
    let run = runs(&flags)
        .into_iter()
        .find(|(lo, hi)| (*lo..=*hi).contains(&start))?;
    Some(refine(&stable, &grid, run))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::single::tests::law;
    use crate::LinearPlant;
    use tddob_control::{AccelerationSource, Compensation, QFilter};

    fn delayed() -> Compensation {
        Compensation::Observer {
            q_filter: QFilter::Identity,
            acceleration: AccelerationSource::DelayedAcceleration,
        }
    }

    #[test]
    fn the_td_dob_bound_is_two_times_the_mass_for_a_fast_loop() {
        let plant = LinearPlant {
            mass: 1.0,
            damping: 2.0,
            stiffness: 10.0,
        };
        let build = |s: f64| ClosedLoop::new(&plant, &law(delayed(), s), 1e-3, 0).ok();
        // Below the interval the observer is too slow for the outer loop (T·m/m̂ ≫ 1/ω).
        let [lo, hi] = stable_interval(build, 1.0).unwrap();
        assert!(lo < 0.01, "{lo}");
        // The sampled bound sits just below the paper's 2 (the plant's own b, k over one
        // period); simulated: 1.975 holds, 1.985 diverges.
        assert!(hi > 1.97 && hi < 2.0, "{hi}");
    }
}
