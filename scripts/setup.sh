#!/usr/bin/env bash
# Installs every Debian package the workspace needs. Idempotent: it runs `apt-get update` and
# `apt-get install` only when something is missing, and does nothing otherwise.
# Run as root on Debian 12 (bookworm).
set -euo pipefail

PACKAGES=(
  # toolchain and build
  cmake g++ pkg-config ccache git
  colcon python3-colcon-cmake python3-colcon-ros python3-colcon-test-result
  python3-colcon-metadata python3-colcon-package-information python3-colcon-package-selection
  python3-colcon-parallel-executor python3-colcon-output python3-colcon-defaults
  python3-colcon-library-path python3-colcon-recursive-crawl python3-colcon-bash
  python3-colcon-devtools python3-colcon-notification
  clang-format clang-tidy
  # cavla_common and the command line
  libeigen3-dev libhdf5-dev libyaml-cpp-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libcli11-dev libgtest-dev libbenchmark-dev
  # cavla_bridge
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools openssl
  # cavla_waypoints
  libompl-dev coinor-libipopt-dev liburdfdom-dev libkdl-parser-dev liborocos-kdl-dev
  libfcl-dev liboctomap-dev
  # cavla_depth / cavla_roi
  libpcl-dev libopencv-dev
  # cavla_core
  libtorch-dev libcpp-httplib-dev
  # an optimized BLAS for libtorch's linear layers (Debian's default libblas3 is the reference one)
  libopenblas0-openmp
  # cavla_sim
  libmujoco-dev libosmesa6-dev libegl-dev
)

missing=()
for p in "${PACKAGES[@]}"; do
  # dpkg-query reports "install ok installed" only for a fully installed package.
  if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" != "install ok installed" ]; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup.sh: all ${#PACKAGES[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  echo "setup.sh: missing packages (${missing[*]}); run as root" >&2
  exit 1
fi

echo "setup.sh: installing ${#missing[@]} missing packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup.sh: done"
