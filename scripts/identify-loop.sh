#!/usr/bin/env bash
# The loop, shown: learn a rig whose parameters are far from the defaults.
#
#   1. a twin of a rig that differs from the defaults (out/loop/far.toml): its bellows are 35 %
#      stiffer with 10 % less area (the static gain is 2/3 of the default's) and 45 % more damped
#      (the time constant is 0.87 s, not 0.6 s);
#   2. calibrate it (the staircase, against its tracker);
#   3. replay the DEFAULT model's trajectories on it, open loop: the steps to 40/60/70 % (80 % needs
#      more than 140 kPa on this stiffer rig) and the
#      sine from 30 to 60 % (3 cycles/min);
#   4. rispa identify: from the staircase and those replays, per SPA the static map, the time
#      constant and the valve lag, with standard errors and the fit on held-out repeats;
#   5. regenerate with the identified model (rispa generate --params model.toml) and replay again;
#   6. print the open-loop errors before and after.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet -p rispa-cli
rispa="$root/target/release/rispa"
seed=11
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
twin=(--rig mock --rig-config "$dir/far.toml" --seed "$seed" --speed max)
"$rispa" calibrate "${twin[@]}" -o "$dir/cal.json"
replay() { # trajectory, output
    "$rispa" replay "$1" "${twin[@]}" --repeats "$repeats" --calibration "$dir/cal.json" \
        -o "$2" 2>/dev/null
}
# Step to OCCLUSION with the model of PARAMS ("" = the defaults), replayed to OUT.
experiments() { # label, params-flag...
    local label="$1"
    shift
    for occlusion in 0.4 0.6 0.7; do
        "$rispa" generate symmetric --occlusion "$occlusion" "$@" \
            -o "$dir/$label-step-$occlusion.mcap" 2>/dev/null
        replay "$dir/$label-step-$occlusion.mcap" "$dir/$label-step-$occlusion.run.mcap"
    done
    "$rispa" generate peristaltic --amplitude 0.6 --baseline 0.3 --cycles 2 "$@" \
        -o "$dir/$label-sine.mcap" 2>/dev/null
    replay "$dir/$label-sine.mcap" "$dir/$label-sine.run.mcap"
}
experiments default
echo
echo "== rispa identify (the staircase and the default model's replays)"
"$rispa" identify "$dir/cal.staircase.mcap" "$dir"/default-*.run.mcap -o "$dir/model.toml"
experiments identified --params "$dir/model.toml"
metric() { # file, field
    "$rispa" analyze "$1" --json | python3 -c "import json, sys; print(f\"{100 * json.load(sys.stdin)['$2']:.2f}\")"
}
echo
echo "== Open loop on the far twin, $repeats repeats, median over SPAs (per cent occlusion)"
printf '  %-32s %14s %17s %8s\n' "experiment" "default model" "identified model" "ratio"
row() { # label, before, after
    printf '  %-32s %12s %% %15s %% %8s\n' "$1" "$2" "$3" \
        "$(python3 -c "print(f'{$2 / max($3, 1e-9):.1f}x')")"
}
for occlusion in 0.4 0.6 0.7; do
    row "step to $occlusion: |final error|" \
        "$(metric "$dir/default-step-$occlusion.run.mcap" median_abs_error)" \
        "$(metric "$dir/identified-step-$occlusion.run.mcap" median_abs_error)"
done
row "sine 0.3-0.6: tracking std" \
    "$(metric "$dir/default-sine.run.mcap" median_tracking_std)" \
    "$(metric "$dir/identified-sine.run.mcap" median_tracking_std)"
row "sine 0.3-0.6: |tracking bias|" \
    "$(metric "$dir/default-sine.run.mcap" median_tracking_bias | tr -d -)" \
    "$(metric "$dir/identified-sine.run.mcap" median_tracking_bias | tr -d -)"
echo "(40 % lies in the unfolding region, where a linear model cannot hold either way: rispa generate --calibration uses the nonlinear map.)"
