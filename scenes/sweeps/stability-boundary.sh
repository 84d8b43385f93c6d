#!/usr/bin/env bash
# The paper's stability boundary 0 < m̂ < 2m, and the TD-DOB's error against the control period,
# on the four paper plants, linear (scenes/paper) and on the Rapier 1-DOF arm
# (scenes/paper-rapier). Writes out/sweeps/<set>/<plant>/{nominal-scale,period}/summary.csv
# and plot.{svg,png} beside each, and the m̂/m × T map of plant2 in out/sweeps/map.
#
# Run from anywhere: scenes/sweeps/stability-boundary.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
tddob=(cargo run -q -p tddob --)
scales=0.1,0.3,0.5,0.7,0.9,1.0,1.1,1.3,1.5,1.7,1.9,1.95,2.05,2.1,2.3,2.5
periods=0.0005,0.001,0.002,0.005,0.01,0.02
for set in paper paper-rapier; do
  for scene in scenes/$set/*.toml; do
    out="out/sweeps/$set/$(basename "$scene" .toml)"
    # m̂/m: DOB on from the start, T = 1 ms, 3 s.
    "${tddob[@]}" sweep "$scene" --grid controller.nominal_scale=$scales \
      --set controller.switch_on_time=0 --set control_period=0.001 --set duration=3 \
      --out "$out/nominal-scale"
    # T at m̂ = m: the DOB-on error grows with the delay.
    "${tddob[@]}" sweep "$scene" --grid control_period=$periods --out "$out/period"
  done
done

# The map m̂/m × T on plant2 (the README's stability map, scenes/figures/plant2-stability-map.png),
# and a figure of every sweep above (tddob plot: log axes where the grid is geometric).
"${tddob[@]}" sweep scenes/paper/plant2-damped.toml \
  --grid controller.nominal_scale=0.1,0.3,0.5,0.7,0.9,1.0,1.1,1.3,1.5,1.7,1.9,2.1,2.3 \
  --grid control_period=$periods \
  --set controller.switch_on_time=0 --set duration=3 --out out/sweeps/map/plant2-damped
"${tddob[@]}" plot out/sweeps/map/plant2-damped --out out/sweeps/map/plant2-damped/map.png
for summary in out/sweeps/paper*/*/*/summary.json; do
  "${tddob[@]}" plot "$(dirname "$summary")"
done
