#!/usr/bin/env bash
# The whole test suite, as the README's test command and CI run it:
#   1. the Rust workspace (cargo test --release --workspace);
#   2. the Python package: its wheel built with maturin into a fresh virtual environment
#      (target/py-test-venv, with numpy and pytest from PyPI), then its pytest suite, which
#      compares its images with the command line's.
# PYTHON picks the interpreter (default python3, 3.9 or newer). SKIP_RUST=1 runs part 2 only.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${SKIP_RUST:-}" ]; then
  cargo test --release --workspace
fi
cargo build --release --bin manylights
python=${PYTHON:-python3}
venv=target/py-test-venv
rm -rf "$venv" target/wheels
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.16,<2" "numpy>=1.21" "pytest>=7" "ray==2.60.0"
"$venv/bin/maturin" build --quiet --release -m crates/manylights-py/Cargo.toml -o target/wheels
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps target/wheels/manylights-*.whl
MANYLIGHTS_CLI="$PWD/target/release/manylights" "$venv/bin/python" -m pytest -q crates/manylights-py/tests
