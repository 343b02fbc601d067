#!/usr/bin/env bash
# Installs the Debian 12 packages fathom builds with, when any is missing. Idempotent:
# when everything is present it only checks. Used by demo.sh and test.sh.
set -euo pipefail

packages=(
  cmake ninja-build g++ pkg-config
  libinsighttoolkit5-dev libgdcm-dev    # volume readers (NRRD, MetaImage, NIfTI, DICOM)
  libtbb-dev                            # oneTBB: the only threading library
  libpng-dev                            # PNG in and out, in-process
  libopenimageio-dev openimageio-tools  # EXR/TIFF (a module loaded on use); the tools satisfy its pkg-config file
  libembree-dev libxsimd-dev xtl-dev    # ray packets and SIMD (fast renderer)
  libcli11-dev nlohmann-json3-dev zlib1g-dev
  libdeflate-dev                        # inflates the .fvb block index (zlib streams) 2.3x faster
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox                           # the plots of `fathom bench report` (pngcairo)
)
if [[ "${FATHOM_WITH_CLANG:-1}" == 1 ]]; then
  packages+=(clang libclang-rt-14-dev)  # libFuzzer smoke runs of the file parsers
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}" >&2
  SUDO=""
  if [[ $(id -u) != 0 ]]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
