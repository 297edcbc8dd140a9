#!/usr/bin/env bash
# The project's tests: the Rust crate's (`cargo test --release --no-fail-fast`: a failing
# test binary does not hide the ones after it from the count), then the Python package's
# (pytest on python/tests, in a virtual environment under target/pyenv with maturin, numpy,
# pandas, matplotlib and pytest from PyPI, the package built by `maturin develop`). Each
# suite ends with cargo's "test result:" lines; the exit status is the worse of the two.
set -uo pipefail
cd "$(dirname "$0")"
cargo test --release --no-fail-fast "$@"
rust=$?
venv=target/pyenv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" || { echo "test.sh: python3 -m venv failed (Debian: apt-get install python3-venv)"; exit 1; }
fi
"$venv/bin/pip" install -q --disable-pip-version-check maturin pytest numpy pandas matplotlib || exit 1
(cd python && VIRTUAL_ENV="$PWD/../$venv" PATH="$PWD/../$venv/bin:$PATH" maturin develop --release -q) || exit 1
"$venv/bin/python" -m pytest -q python/tests
py=$?
exit $((rust != 0 || py != 0))
