#!/usr/bin/env bash
# The loop, shown: learn a rig whose parameters are far from the defaults, then predict before
# looking — on draws of the rig the model never saw.
#
#   1. a twin of a rig that differs from the defaults (out/loop/far.toml): its bellows are 35 %
#      stiffer with 10 % less area (the static gain is 2/3 of the default's) and 45 % more damped
#      (the time constant is 0.87 s, not 0.6 s);
#   2. on its draw with seed 11: calibrate it both ways (the staircase up and down, against its
#      tracker) and replay the DEFAULT model's trajectories on it, open loop: the steps to
#      40/60/70 % (80 % needs more than 140 kPa on this stiffer rig), the sine from 30 to 60 %
#      (3 cycles/min) and an asymmetric shape;
#   3. rispa identify: from that staircase and those replays, per SPA the static map, the time
#      constant and the valve lag, with standard errors and the fit on held-out repeats;
#   4. regenerate with the identified model (rispa generate --params model.toml);
#   5. predict: on three fresh draws of the same twin (seeds 12, 13, 14; each calibrated, fresh
#      repeats), replay the default model's and the identified model's trajectories;
#   6. print, per experiment, the open-loop error of each model on the fresh draws: the median
#      and the range over the three seeds.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet -p rispa-cli
rispa="$root/target/release/rispa"
learn_seed=11
fresh_seeds=(12 13 14)
repeats=6
dir=out/loop
mkdir -p "$dir"
cat >"$dir/far.toml" <<'EOF'
# A rig unlike the defaults (rispa rig template mock lists every key).
[plant]
stiffness_scale = 1.35
area_scale = 0.9
damping_scale = 1.45
EOF
twin() { # seed
    echo --rig mock --rig-config "$dir/far.toml" --seed "$1" --speed max
}
calibrate() { # seed
    # shellcheck disable=SC2046
    "$rispa" calibrate $(twin "$1") --direction both -o "$dir/cal-$1.json" >/dev/null
}
replay() { # seed, trajectory, output
    # shellcheck disable=SC2046
    "$rispa" replay "$2" $(twin "$1") --repeats "$repeats" --calibration "$dir/cal-$1.json" \
        -o "$3" >/dev/null 2>&1
}
experiments=(step-0.4 step-0.6 step-0.7 sine asym)
generate() { # label, params-flag...
    local label="$1"
    shift
    for occlusion in 0.4 0.6 0.7; do
        "$rispa" generate symmetric --occlusion "$occlusion" "$@" \
            -o "$dir/$label-step-$occlusion.mcap" 2>/dev/null
    done
    "$rispa" generate peristaltic --amplitude 0.6 --baseline 0.3 --cycles 2 "$@" \
        -o "$dir/$label-sine.mcap" 2>/dev/null
    "$rispa" generate asymmetric --occlusion 0.5,0.6,0.7,0.6,0.5 "$@" \
        -o "$dir/$label-asym.mcap" 2>/dev/null
}

echo "== Learn on seed $learn_seed: a staircase both ways, the default model's replays"
calibrate "$learn_seed"
generate default
for e in "${experiments[@]}"; do
    replay "$learn_seed" "$dir/default-$e.mcap" "$dir/learn-default-$e.run.mcap"
done
echo
echo "== rispa identify (the staircase and the default model's replays of seed $learn_seed)"
"$rispa" identify "$dir/cal-$learn_seed.staircase.mcap" "$dir"/learn-default-*.run.mcap -o "$dir/model.toml"
generate identified --params "$dir/model.toml"

echo
echo "== Predict on fresh draws of the twin (seeds ${fresh_seeds[*]}, each calibrated, $repeats fresh repeats)"
for seed in "${fresh_seeds[@]}"; do
    calibrate "$seed"
    for model in default identified; do
        for e in "${experiments[@]}"; do
            replay "$seed" "$dir/$model-$e.mcap" "$dir/fresh-$seed-$model-$e.run.mcap"
        done
    done
done
# The median and range over the fresh seeds of an analyze field, in per cent (absolute values).
over_seeds() { # model, experiment, field
    local values=()
    for seed in "${fresh_seeds[@]}"; do
        values+=("$("$rispa" analyze "$dir/fresh-$seed-$1-$2.run.mcap" --json |
            python3 -c "import json, sys; print(abs(100 * json.load(sys.stdin)['$3']))")")
    done
    python3 -c "import statistics, sys
v = [float(x) for x in sys.argv[1:]]
print(f'{statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})')" "${values[@]}"
}
echo
echo "== Open loop on the fresh draws, median over SPAs, per cent occlusion: median (range) over the seeds"
printf '  %-34s %22s %22s\n' "experiment" "default model" "identified model"
row() { # label, experiment, field
    printf '  %-34s %22s %22s\n' "$1" "$(over_seeds default "$2" "$3")" "$(over_seeds identified "$2" "$3")"
}
for occlusion in 0.4 0.6 0.7; do
    row "step to $occlusion: |final error|" "step-$occlusion" median_abs_error
done
row "sine 0.3-0.6: tracking std" sine median_tracking_std
row "sine 0.3-0.6: |tracking bias|" sine median_tracking_bias
row "asymmetric 50-70 %: |final error|" asym median_abs_error
echo "(40 % lies in the unfolding region, where a linear model cannot hold either way: rispa generate --calibration uses the nonlinear map.)"
