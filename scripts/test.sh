#!/usr/bin/env bash
# Every test: formatting, clippy, the Rust tests (unit, integration, doc, CLI),
# the linux feature, and the Python suite against SciPy and python-control.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
echo "== cargo fmt --check"
cargo fmt --all --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo doc -D warnings"
# Every crate's docs build without a broken link (the Python extension is documented by its stubs).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --exclude rispa-py --quiet
echo "== cargo test"
# rispa-py is a Python extension (linked by the interpreter), so it is tested from pytest.
cargo test --workspace --exclude rispa-py --quiet
echo "== the linux feature (the real rig's backend): clippy and the unit tests"
# The whole workspace, not `-p rispa-hw`: a package selection of its own
# resolves its dependencies' features anew and rebuilds all of them. With the
# workspace's feature set (and libc's pinned in rispa-hw/Cargo.toml) only
# rispa-hw and what sits above it are built again.
linux=(--workspace --features rispa-hw/linux,rispa-cli/linux)
cargo clippy "${linux[@]}" --all-targets --quiet -- -D warnings
cargo test "${linux[@]}" --exclude rispa-py --lib --quiet
# The criterion benches (benches/) are type-checked by the clippy runs above
# (--all-targets); `cargo bench` builds and runs them (BENCHMARKS.md).
echo "== python"
bash "$root/scripts/setup-venv.sh"
# The CLI-against-Python tests use the binary cargo test just built.
RISPA_CLI="$root/target/debug/rispa" "$root/.venv/bin/python" -m pytest -q "$root/tests/python"
echo "== python stubs: mypy --strict and stubtest"
# The package and a typed use of its API (tests/python/typed_usage.py)
# type-check against the stubs, and the stubs say what the compiled module
# takes (what stubtest may not compare is in tests/python/stubtest-allowlist.txt).
MYPYPATH="$root/python" "$root/.venv/bin/python" -m mypy --strict --cache-dir=/dev/null "$root/python/rispa" "$root/tests/python/typed_usage.py"
"$root/.venv/bin/python" -m mypy.stubtest rispa._rispa --allowlist "$root/tests/python/stubtest-allowlist.txt"
