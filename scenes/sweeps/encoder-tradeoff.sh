#!/usr/bin/env bash
# The TD-DOB's encoder trade-off, measured: plant 2 (scenes/sensors/plant2-encoder.toml) and the
# Panda (scenes/arms/panda-encoder.toml) swept over encoder resolution (2^12 … 2^20 counts) × T ×
# first-order Q bandwidth. Each run steps a noise-free twin beside it (`metrics.sensor_noise`),
# so its metrics hold the torque and error the encoder causes, beside what the analysis
# predicts (`prediction.noise`). Writes out/sweeps/encoder/<scene>/, draws the README's figures
# with `tddob plot` (RMS torque noise against RMS tracking error, a curve per resolution and T
# through the Q bandwidths: scenes/figures/<scene>-trade-off.png), and prints the
# README's tables (scenes/sweeps/trade_off_table.py, into scenes/sweeps/encoder-tradeoff.md).
#
# Run from anywhere: scenes/sweeps/encoder-tradeoff.sh   (12 s on 2 cores once built)
set -euo pipefail
cd "$(dirname "$0")/../.."
tddob=(cargo run -q -p tddob --)
counts=4096,16384,65536,262144,1048576
periods=0.001,0.002
bandwidths=10,30,100,300,1000

# sweep SCENE JOINT WINDOW
sweep() {
  local name out metric
  name=$(basename "$1" .toml)
  out="out/sweeps/encoder/$name"
  metric="joints.$2.windows.$3"
  "${tddob[@]}" sweep "$1" --grid sensors.encoder_resolution=$counts \
    --grid control_period=$periods --grid controller.q_filter.bandwidth=$bandwidths --out "$out" >&2
  "${tddob[@]}" plot "$out" --x "$metric.sensor_noise.torque_rms" --y "$metric.rms_error" \
    --along controller.q_filter.bandwidth --out "scenes/figures/$name-trade-off.png" >&2
  python3 scenes/sweeps/trade_off_table.py "$out/summary.json" "$2" "$3"
}

{
  sweep scenes/sensors/plant2-encoder.toml y settled
  sweep scenes/arms/panda-encoder.toml panda_joint1 carrying
} | tee scenes/sweeps/encoder-tradeoff.md
