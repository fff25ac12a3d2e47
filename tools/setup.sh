# Sourced by tools/demo.sh and tools/test.sh: installs what a fresh Debian machine lacks
# (compiler, CMake, GoogleTest, Embree 3, Python headers and venv), then builds and installs
# hitscan into .venv with its Python dependencies. Safe to run again: it only installs what is
# missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

need_apt=()
command -v g++ >/dev/null || need_apt+=(g++)
command -v cmake >/dev/null || need_apt+=(cmake)
command -v python3 >/dev/null || need_apt+=(python3)
dpkg -s libgtest-dev >/dev/null 2>&1 || [ -f /usr/include/gtest/gtest.h ] || need_apt+=(libgtest-dev)
# Embree 3, for the C++ peer of `hitscan bench --compare embree` (bench/embree3_peer.cpp).
dpkg -s libembree-dev >/dev/null 2>&1 || [ -f /usr/include/embree3/rtcore.h ] || need_apt+=(libembree-dev)
# The system libraries Open3D's wheel links (the Open3D adapter's tests compare against it).
for lib in libusb-1.0-0 libgl1 libegl1 libx11-6; do
  dpkg -s "$lib" >/dev/null 2>&1 || need_apt+=("$lib")
done
if command -v python3 >/dev/null; then
  python3 -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
    || need_apt+=(python3-dev)
  python3 -c 'import ensurepip' 2>/dev/null || need_apt+=(python3-venv)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "== installing Debian packages: ${need_apt[*]}"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv"
  python3 -m venv .venv
fi
export PATH="$PWD/.venv/bin:$PATH"
echo "== installing hitscan and its Python dependencies into .venv"
python -m pip install -q --upgrade pip
python -m pip install -q "scikit-build-core>=0.10" "nanobind>=2.4"
python -m pip install -q --no-build-isolation ".[all,test]"
