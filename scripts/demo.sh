#!/usr/bin/env bash
# The main job: the paper's whole experiment set on the mock rig (the default twin), end to end.
#
#   1. calibrate the (seeded) mock rig: the -80 → 140 kPa staircase, 5 kPa steps of 5 s,
#      against its simulated tracker;
#   2. Table 2: generate the symmetric 40/60/80 % LQR trajectories from the linear model (as the
#      paper did) and with the calibrated per-SPA feed-forward, replay each 10 times open loop
#      (the paper's method) and closed loop (online LQR on the calibrated sensors);
#   3. Fig. 10: the asymmetric shapes, an arbitrary one and the full closure (four SPAs at
#      80 kPa, one driven to the centre), 10 times open loop;
#   4. Fig. 11: the peristaltic sine at 3 cycles/min with 40/60/80 % peaks, 10 times open loop;
#   5. analyze each: median ± standard deviation over the repeats, the error, the settling time
#      (to the final value and to the target), the tracking bias, std and spread over repeats,
#      each set printed beside the paper's figure;
#   6. the summary beside the paper: the step errors on this seed and their median and range
#      over five more draws of the twin (each calibrated, 3 repeats), and what of the twin was
#      chosen with the paper in mind;
#   7. report: one HTML page with the tables beside the paper's numbers and every figure.
#
# Everything lands in out/: cal.json (+ cal.staircase.mcap), trajectories, recordings,
# report.html and a Foxglove layout (rispa-layout.json).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet -p rispa-cli
rispa="$root/target/release/rispa"
seed=7
repeats=10
mkdir -p out
# A number from `rispa analyze --json` as a percentage: field [scale].
metric() { # file, field
    "$rispa" analyze "$1" --json | python3 -c "import json, sys; v = json.load(sys.stdin)['$2']; print('-' if v is None else f'{100 * v:.1f} %')"
}
"$rispa" calibrate --rig mock --seed "$seed" --speed max -o out/cal.json
replay() { # trajectory, output, extra flags...
    local trajectory="$1" output="$2"
    shift 2
    "$rispa" replay "$trajectory" --rig mock --seed "$seed" --speed max --repeats "$repeats" \
        --calibration out/cal.json -o "$output" "$@" 2>/dev/null
}

echo
echo "==== Table 2: symmetric steps to 40 / 60 / 80 % (paper: errors 7 / 1.5 / 1 %, settling about 3 s)"
for occlusion in 0.4 0.6 0.8; do
    "$rispa" generate symmetric --occlusion "$occlusion" -o "out/sym-$occlusion.mcap" 2>/dev/null
    "$rispa" generate symmetric --occlusion "$occlusion" --calibration out/cal.json \
        -o "out/sym-$occlusion-cal.mcap" 2>/dev/null
done
echo
echo "== Open loop, the linear model's LQR pressures (the paper's experiment)"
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
echo "==== Fig. 10: asymmetric occlusion (paper: the shape follows the simulation; full closure with 4 × 80 kPa + 1 × 140 kPa)"
# An arbitrary shape (the paper's Fig. 6b values are not in our copy of the paper), and the full
# closure: 78 % is what 80 kPa holds on the linear model, 100 % takes 135 kPa on it (the paper
# applied 140 kPa; the twin's tip stops at the centre either way).
"$rispa" generate asymmetric --occlusion 0.5,0.7,0.8,0.6,0.4 -o out/asym-arbitrary.mcap 2>/dev/null
"$rispa" generate asymmetric --occlusion 1.0,0.78,0.78,0.78,0.78 -o out/asym-full.mcap 2>/dev/null
for shape in arbitrary full; do
    replay "out/asym-$shape.mcap" "out/open-asym-$shape.mcap"
    "$rispa" analyze "out/open-asym-$shape.mcap"
done

echo
echo "==== Fig. 11: the peristaltic sine at 3 cycles/min, 20 % trough, 40 / 60 / 80 % peaks (paper: std 8 / 2.5 / 1.7 %)"
for peak in 0.4 0.6 0.8; do
    "$rispa" generate peristaltic --amplitude "$peak" --frequency-cpm 3 --cycles 2 \
        -o "out/sine-$peak.mcap" 2>/dev/null
    replay "out/sine-$peak.mcap" "out/open-sine-$peak.mcap"
    "$rispa" analyze "out/open-sine-$peak.mcap"
done

# The steps again on five other draws of the twin (each calibrated, 3 repeats): the spread over seeds.
other_seeds=(1 2 3 4 5)
mkdir -p out/seeds
for s in "${other_seeds[@]}"; do
    "$rispa" calibrate --rig mock --seed "$s" --speed max -o "out/seeds/cal-$s.json" >/dev/null
    for occlusion in 0.4 0.6 0.8; do
        "$rispa" replay "out/sym-$occlusion.mcap" --rig mock --seed "$s" --speed max --repeats 3 \
            --calibration "out/seeds/cal-$s.json" -o "out/seeds/open-$occlusion-$s.mcap" >/dev/null 2>&1
    done
done
# Median and range over the other seeds of an analyze field, in per cent: occlusion, field.
over_seeds() {
    local values=()
    for s in "${other_seeds[@]}"; do
        values+=("$("$rispa" analyze "out/seeds/open-$1-$s.mcap" --json |
            python3 -c "import json, sys; print(100 * json.load(sys.stdin)['$2'])")")
    done
    python3 -c "import statistics, sys
v = [float(x) for x in sys.argv[1:]]
print(f'{statistics.median(v):.1f} % ({min(v):.1f}–{max(v):.1f} %)')" "${values[@]}"
}
echo
echo "==== The experiment set beside the paper (open loop, the linear model's pressures, $repeats repeats, median over SPAs)"
echo "  The twin's values come from the paper, data sheets, or were chosen (rispa rig template mock says which);"
echo "  its SPA spread was set to the paper's 8 % and its repeat-to-repeat scatter chosen with the paper's sine"
echo "  spreads in mind; none was fitted to the step errors below."
printf '  %-34s %-12s %-26s %s\n' "experiment" "paper" "rispa (twin, seed $seed)" "seeds ${other_seeds[*]}: median (range)"
paper_error=(7 1.5 1)
k=0
for occlusion in 0.4 0.6 0.8; do
    printf '  %-34s %-12s %-26s %s\n' "step to $(python3 -c "print(f'{100 * $occlusion:.0f} %')") |error|" \
        "${paper_error[$k]} %" "$(metric "out/open-$occlusion.mcap" median_abs_error)" \
        "$(over_seeds "$occlusion" median_abs_error)"
    k=$((k + 1))
done
printf '  %-34s %-12s %s\n' "arbitrary asymmetric |error|" "(figure)" "$(metric out/open-asym-arbitrary.mcap median_abs_error)"
printf '  %-34s %-12s %s\n' "full closure |error|" "(closes)" "$(metric out/open-asym-full.mcap median_abs_error)"
paper_spread=(8 2.5 1.7)
k=0
for peak in 0.4 0.6 0.8; do
    printf '  %-34s %-12s %s\n' "sine to $(python3 -c "print(f'{100 * $peak:.0f} %')") spread over repeats" \
        "${paper_spread[$k]} %" "$(metric "out/open-sine-$peak.mcap" median_repeat_spread) (tracking std over time $(metric "out/open-sine-$peak.mcap" median_tracking_std), bias $(metric "out/open-sine-$peak.mcap" median_tracking_bias))"
    k=$((k + 1))
done
echo
echo "Recordings are in $root/out/ (Foxglove, rispa.read() in Python, or rispa analyze --json)."
echo "Learn a rig that differs from the defaults: scripts/identify-loop.sh (twin → identify → regenerate)."
"$rispa" report out -o out/report.html
"$rispa" layout -o out/rispa-layout.json >/dev/null
echo "Report: $root/out/report.html (open it in a browser; it needs no network). Foxglove layout: $root/out/rispa-layout.json"
