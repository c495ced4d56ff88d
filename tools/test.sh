#!/usr/bin/env bash
# The whole test suite, as the README's test command and CI run it:
#   1. a throwaway PostgreSQL server on 127.0.0.1 (Debian's postgresql, installed if
#      missing), for the render service's tests against PostgreSQL; stopped at the end;
#   2. the Rust workspace (cargo test --release --workspace), the service's tests included;
#   3. the Python package: its wheel built with maturin into a fresh virtual environment
#      (target/py-test-venv, with numpy, pytest and Ray from PyPI), then its pytest suite,
#      which compares its images with the command line's;
#   4. the render gallery in headless Chromium (Debian's chromium, installed if missing,
#      driven by playwright-core from npm), which keeps its screenshots in
#      target/screenshots.
# PYTHON picks the interpreter (default python3, 3.9 or newer). SKIP_RUST=1, SKIP_PYTHON=1
# and SKIP_BROWSER=1 leave a part out.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

apt_install() {
  local sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@" >/dev/null
}

# --- 1. PostgreSQL ---
pgbin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1 || true)
if [ -z "$pgbin" ]; then
  apt_install postgresql
  pgbin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
fi
pgdir=$(mktemp -d /tmp/manylights-pg.XXXXXX)
pgport=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
as_pg() {
  # initdb refuses root: the server runs as the postgres user there
  if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}
[ "$(id -u)" = 0 ] && chown postgres "$pgdir"
as_pg "$pgbin/initdb" -D "$pgdir/db" -A trust -U manylights >/dev/null
as_pg "$pgbin/pg_ctl" -D "$pgdir/db" -l "$pgdir/log" -w \
  -o "-c listen_addresses=127.0.0.1 -p $pgport -k $pgdir -c fsync=off" start >/dev/null
stop_pg() { as_pg "$pgbin/pg_ctl" -D "$pgdir/db" -m fast -w stop >/dev/null 2>&1 || true; rm -rf "$pgdir"; }
trap stop_pg EXIT
export MANYLIGHTS_TEST_POSTGRES="postgres://manylights@127.0.0.1:$pgport/postgres"

# --- 2. Rust ---
if [ -z "${SKIP_RUST:-}" ]; then
  cargo test --release --workspace
fi
cargo build --release --bin manylights

# --- 3. Python ---
if [ -z "${SKIP_PYTHON:-}" ]; then
  python=${PYTHON:-python3}
  venv=target/py-test-venv
  rm -rf "$venv" target/wheels
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.16,<2" "numpy>=1.21" "pytest>=7" "ray==2.60.0"
  "$venv/bin/maturin" build --quiet --release -m crates/manylights-py/Cargo.toml -o target/wheels
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps target/wheels/manylights-*.whl
  MANYLIGHTS_CLI="$root/target/release/manylights" "$venv/bin/python" -m pytest -q crates/manylights-py/tests
fi

# --- 4. the gallery in a browser ---
if [ -z "${SKIP_BROWSER:-}" ]; then
  command -v chromium >/dev/null || apt_install chromium
  browser=target/browser-test
  mkdir -p "$browser"
  if [ ! -d "$browser/node_modules/playwright-core" ]; then
    (cd "$browser" && npm install --silent --no-audit --no-fund --no-save playwright-core@1 >/dev/null)
  fi
  NODE_PATH="$root/$browser/node_modules" MANYLIGHTS_CLI="$root/target/release/manylights" \
    node crates/manylights-serve/tests/gallery.cjs
fi
