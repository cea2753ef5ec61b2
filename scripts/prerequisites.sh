#!/usr/bin/env bash
# Installs what building bliss needs and a fresh machine may lack: cmake and libclang
# (bindgen) for the bundled HiGHS solver, fontconfig and a font for the PNG plots, and
# Python's venv for the Python API's tests.
# Idempotent: does nothing when all are present.
set -euo pipefail

need=()
command -v cmake >/dev/null 2>&1 || need+=(cmake)
# bindgen needs libclang itself (libclang-cpp, which some images carry, is not enough).
if ! dpkg -s libclang-dev >/dev/null 2>&1; then
  need+=(libclang-dev)
fi
# plotters finds fonts through fontconfig (built against it, so the -dev package).
if ! dpkg -s libfontconfig1-dev >/dev/null 2>&1; then
  need+=(libfontconfig1-dev pkg-config)
fi
if ! dpkg -s fonts-dejavu-core >/dev/null 2>&1; then
  need+=(fonts-dejavu-core)
fi
# The Python API's tests (make test) build it in a virtual environment.
if ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  need+=(python3-venv python3-pip)
fi
if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi
echo "bliss: installing build prerequisites: ${need[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
if ! $SUDO apt-get install -y --no-install-recommends "${need[@]}" >/dev/null 2>&1; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y --no-install-recommends "${need[@]}"
fi
