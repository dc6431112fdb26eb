#!/usr/bin/env bash
# Installs gasgrain's build and run dependencies from Debian's archive (only what is missing).
set -euo pipefail
pkgs=(build-essential cmake pkg-config libtbb-dev libeigen3-dev libsuitesparse-dev libfftw3-dev
      libbenchmark-dev libgtest-dev libgmock-dev libtomlplusplus-dev libcli11-dev libfmt-dev libhdf5-dev
      libpng-dev zlib1g-dev python3 python3-numpy python3-matplotlib python3-h5py python3-scipy
      libopenmpi-dev openmpi-bin  # optional at configure time: mpirun -np N gasgrain run (docs/SCALING.md)
      libpetsc-real-dev  # optional at configure time: gas.solver = "petsc" (with hypre)
      clang libclang-rt-14-dev)  # the fuzz build (tools/test-all): clang 14 and its libFuzzer/sanitizer runtimes
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "gasgrain setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
