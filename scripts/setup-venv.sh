#!/usr/bin/env bash
# Creates .venv (if missing) with the Python tools the demo and tests need, and
# installs rispa into it from this checkout. Sourced by demo.sh and test.sh.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r "$root/tests/python/requirements.txt"
# Build and install the extension with maturin, as a user's `pip install .` does.
"$venv/bin/python" -m pip install --quiet "$root"
