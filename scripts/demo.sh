#!/usr/bin/env bash
# The main job: the paper's three symmetric steps (40, 60, 80 % occlusion),
# generated as LQR pressure trajectories and summarised with `rispa info`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet -p rispa-cli
rispa="$root/target/release/rispa"
mkdir -p out
for occlusion in 0.4 0.6 0.8; do
    "$rispa" generate symmetric --occlusion "$occlusion" -o "out/symmetric-$occlusion.mcap"
    "$rispa" info "out/symmetric-$occlusion.mcap"
    echo
done
echo "Trajectories are in $root/out/ (open them in Foxglove, or rispa.read() in Python)."
