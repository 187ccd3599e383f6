#!/usr/bin/env bash
# Every test: formatting, clippy, the Rust tests (unit, integration, doc, CLI),
# the benchmarks built, and the Python suite against SciPy and python-control.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
echo "== cargo fmt --check"
cargo fmt --all --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo test"
# rispa-py is a Python extension (linked by the interpreter), so it is tested from pytest.
cargo test --workspace --exclude rispa-py --quiet
echo "== the linux feature (the real rig's backend): clippy, its unit tests, the CLI built with it"
cargo clippy -p rispa-hw -p rispa-cli --features rispa-hw/linux,rispa-cli/linux --all-targets --quiet -- -D warnings
cargo test -p rispa-hw --features linux --lib --quiet
echo "== the criterion benches built"
# In the test profile: the same compile errors as `cargo bench`, without a
# second, optimised build of every dependency (minutes of CI).
cargo build --quiet --bench riccati --bench engine
echo "== python"
bash "$root/scripts/setup-venv.sh"
# The CLI-against-Python tests use the binary cargo test just built.
RISPA_CLI="$root/target/debug/rispa" "$root/.venv/bin/python" -m pytest -q "$root/tests/python"
