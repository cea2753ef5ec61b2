#!/usr/bin/env bash
# The Python API's tests: installs the package (pip install ./python, built by maturin
# against the workspace's release build) into a virtual environment under target/ and
# runs its pytest suite, which also runs the example and compares it with the README.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "./python[test,pandas]"
"$venv/bin/python" -m pytest -q python/tests
