#!/usr/bin/env bash
# The main job: the paper's experiment on the mock rig, end to end.
#
#   1. calibrate the (seeded) mock rig: the -80 → 140 kPa staircase, 5 kPa steps of 5 s;
#   2. generate the symmetric 40/60/80 % LQR trajectories, once from the linear model
#      (as the paper did) and once with the calibrated per-SPA feed-forward;
#   3. replay each 10 times on the mock rig: open loop (the paper's method) and closed
#      loop (online LQR on the calibrated sensors), as fast as the CPU allows;
#   4. analyze: median ± standard deviation over the repeats of the final occlusion,
#      the error, the settling time, and whether the target sits in the nonlinear region.
#
#   5. report: one HTML page with the tables beside the paper's numbers and every figure.
#
# Everything lands in out/: cal.json (+ cal.staircase.mcap), trajectories, recordings,
# report.html and a Foxglove layout (rispa-layout.json).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet -p rispa-cli
rispa="$root/target/release/rispa"
seed=7
mkdir -p out
"$rispa" calibrate --rig mock --seed "$seed" --speed max -o out/cal.json
for occlusion in 0.4 0.6 0.8; do
    "$rispa" generate symmetric --occlusion "$occlusion" -o "out/sym-$occlusion.mcap" 2>/dev/null
    "$rispa" generate symmetric --occlusion "$occlusion" --calibration out/cal.json \
        -o "out/sym-$occlusion-cal.mcap" 2>/dev/null
done
replay() { # trajectory, output, extra flags...
    local trajectory="$1" output="$2"
    shift 2
    "$rispa" replay "$trajectory" --rig mock --seed "$seed" --speed max --repeats 10 \
        --calibration out/cal.json -o "$output" "$@" 2>/dev/null
}
echo
echo "== Open loop, the linear model's LQR pressures (the paper's experiment; it saw 7 %, 1.5 %, 1 %)"
for occlusion in 0.4 0.6 0.8; do
    replay "out/sym-$occlusion.mcap" "out/open-$occlusion.mcap"
    "$rispa" analyze "out/open-$occlusion.mcap"
done
echo
echo "== Open loop, with the calibrated per-SPA feed-forward (rispa generate --calibration)"
for occlusion in 0.4 0.6 0.8; do
    replay "out/sym-$occlusion-cal.mcap" "out/open-cal-$occlusion.mcap"
    "$rispa" analyze "out/open-cal-$occlusion.mcap"
done
echo
echo "== Closed loop: online LQR with integral action on the calibrated sensors (the paper's future work)"
for occlusion in 0.4 0.6 0.8; do
    replay "out/sym-$occlusion.mcap" "out/closed-$occlusion.mcap" --closed-loop
    "$rispa" analyze "out/closed-$occlusion.mcap"
done
echo
echo "Recordings are in $root/out/ (Foxglove, rispa.read() in Python, or rispa analyze --json)."
"$rispa" layout -o out/rispa-layout.json >/dev/null
"$rispa" report out -o out/report.html
echo "Report: $root/out/report.html (open it in a browser; it needs no network). Foxglove layout: $root/out/rispa-layout.json"
