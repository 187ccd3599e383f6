#!/usr/bin/env bash
# The parser fuzzers (cargo-fuzz / libFuzzer, fuzz/ at the workspace root).
#
#   scripts/fuzz.sh seeds                 # (re)write the seed files in fuzz/corpus/<target>/
#   scripts/fuzz.sh run [TARGET...] [-- LIBFUZZER_ARGS]
#                                         # every target (or the named ones) one after
#                                         # another, nice'd, one job; default -runs=1000000
#   scripts/fuzz.sh list                  # the targets
#
# cargo-fuzz is installed from crates.io when missing. It needs nightly-only
# flags (-Z sanitizer, -Z ...); RUSTC_BOOTSTRAP=1 lets the stable toolchain take them.
# New inputs go to fuzz/target/corpus/<target>/ (not committed; fuzz/corpus/ holds
# only the seeds). Crashes land in fuzz/artifacts/<target>/; reproduce one with
#   RUSTC_BOOTSTRAP=1 cargo fuzz run <target> fuzz/artifacts/<target>/crash-...
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
targets=(mcap calibration_json params_toml rig_toml targets_csv)

ensure_cargo_fuzz() {
    # Only for the fuzz build: set for the workspace's own builds it would
    # change their fingerprints and rebuild everything.
    export RUSTC_BOOTSTRAP=1
    if ! cargo fuzz --version >/dev/null 2>&1; then
        echo "== installing cargo-fuzz from crates.io"
        cargo install cargo-fuzz --locked
    fi
}

seeds() {
    # Real inputs of every parser, made by the CLI from the repo's examples.
    echo "== building the CLI for the seeds"
    cargo build --quiet -p rispa-cli
    local rispa="${CARGO_TARGET_DIR:-$root/target}/debug/rispa"
    local tmp
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' RETURN
    local corpus="$root/fuzz/corpus"
    for t in "${targets[@]}"; do mkdir -p "$corpus/$t"; done

    cp crates/rispa-hw/rig.example.toml "$corpus/rig_toml/seed-rig.example.toml"
    cp crates/rispa-hw/rig.dual.example.toml "$corpus/rig_toml/seed-rig.dual.example.toml"

    # The README's parameter file (the first ```toml block).
    awk '/^```toml$/{on=1; next} /^```$/{if(on) exit} on' README.md >"$tmp/params.toml"
    cp "$tmp/params.toml" "$corpus/params_toml/seed-readme.toml"
    printf 'fabrication_spread = 0.0\n\n[spa]\nmass_kg = 0.03\n' >"$corpus/params_toml/seed-small.toml"

    printf 'time_secs,spa0,spa1\n0,0.2,0.2\n0.1,50%%,0.4\n# a comment\n\n0.2,0.8,80%%\n' \
        >"$corpus/targets_csv/seed-header.csv"
    printf '0,0.1\n1.5,0.9\n3,0.3\n' >"$corpus/targets_csv/seed-one-spa.csv"

    # A tiny trajectory (2 SPAs, 0.2 s) and a tiny custom one with its attachments.
    "$rispa" generate symmetric --occlusion 0.6 --spas 2 --duration-secs 0.2 \
        -o "$tmp/sym.mcap" >/dev/null
    "$rispa" generate custom --targets "$corpus/targets_csv/seed-header.csv" --spas 2 \
        --params "$corpus/params_toml/seed-small.toml" -o "$tmp/custom.mcap" >/dev/null
    cp "$tmp/sym.mcap" "$corpus/mcap/seed-symmetric-2spa.mcap"
    cp "$tmp/custom.mcap" "$corpus/mcap/seed-custom-2spa.mcap"
    # A rig recording of it (what rispa analyze reads): one short repeat on the mock.
    "$rispa" replay "$tmp/sym.mcap" --rig mock --spas 2 --speed max --repeats 1 \
        --rest-secs 0.1 --settle-secs 0.1 -o "$tmp/run.mcap" >/dev/null 2>&1
    cp "$tmp/run.mcap" "$corpus/mcap/seed-replay-2spa.mcap"

    # A quick mock calibration: 2 channels, a coarse short staircase.
    "$rispa" calibrate --rig mock --speed max --spas 2 --seed 3 --step-kpa 55 \
        --step-secs 0.5 --sample-at-secs 0.4 -o "$tmp/cal.json" >/dev/null 2>&1
    cp "$tmp/cal.json" "$corpus/calibration_json/seed-mock-2spa.json"
    cp "$tmp/cal.staircase.mcap" "$corpus/mcap/seed-staircase-2spa.mcap"

    for t in "${targets[@]}"; do
        echo "   $t: $(ls "$corpus/$t" | wc -l) seed files"
    done
}

run() {
    local chosen=() extra=()
    while [[ $# -gt 0 ]]; do
        if [[ "$1" == "--" ]]; then shift; extra=("$@"); break; fi
        chosen+=("$1"); shift
    done
    [[ ${#chosen[@]} -gt 0 ]] || chosen=("${targets[@]}")
    [[ ${#extra[@]} -gt 0 ]] || extra=(-runs=1000000)
    ensure_cargo_fuzz
    for t in "${chosen[@]}"; do
        [[ -d "fuzz/corpus/$t" ]] || { echo "no fuzz/corpus/$t: run scripts/fuzz.sh seeds" >&2; exit 2; }
        echo "== fuzz $t ${extra[*]}"
        # libFuzzer adds what it finds to the first directory: a working corpus
        # under the (ignored) build dir, so that only the seeds are committed.
        local work="fuzz/target/corpus/$t"
        mkdir -p "$work"
        # One process (no -jobs: its workers would log to ./fuzz-N.log), nice'd.
        nice -n 10 cargo fuzz run --fuzz-dir fuzz --target-dir fuzz/target "$t" "$work" "fuzz/corpus/$t" -- \
            -print_final_stats=1 "${extra[@]}"
    done
}

case "${1:-}" in
    seeds) seeds ;;
    run) shift; run "$@" ;;
    list) printf '%s\n' "${targets[@]}" ;;
    *) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
