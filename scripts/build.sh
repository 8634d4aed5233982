#!/usr/bin/env bash
# Builds the workspace with colcon. Used by test.sh and demo.sh; safe to run by hand.
#
#   ./scripts/build.sh              RelWithDebInfo into build/ and install/
#   ./scripts/build.sh --sanitize   Debug + ASan/UBSan into build-asan/ and install-asan/, without
#                                   the packages that use libtorch (and those that depend on them)
#   ./scripts/build.sh --print-dirs print "BUILD INSTALL LOG" for the chosen mode and exit
#
# Extra arguments after -- go to colcon build (e.g. -- --packages-select cavla_common).
set -euo pipefail
cd "$(dirname "$0")/.."

sanitize=0
print_dirs=0
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) sanitize=1 ;;
    --print-dirs) print_dirs=1 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;  # the header comment
    *) echo "build.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

if [ "$sanitize" -eq 1 ]; then
  build=build-asan; install=install-asan; logs=log-asan
  cmake_args=(-DCMAKE_BUILD_TYPE=Debug -DCAVLA_SANITIZE=ON -DCAVLA_DEPTH_ENCODER=OFF)
else
  build=build; install=install; logs=log
  cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo)
fi
if [ "$print_dirs" -eq 1 ]; then echo "$build $install $logs"; exit 0; fi

select=()
if [ "$sanitize" -eq 1 ]; then
  # libtorch is not built with sanitizers: skip the packages that need it outright (a top-level
  # find_package). cavla_depth's encoder is an option, switched off by -DCAVLA_DEPTH_ENCODER=OFF
  # above; the pipeline finds cavla_core QUIET and leaves out `train` and `bench policy`.
  torch_pkgs=$( (grep -l '^find_package(Torch' src/*/CMakeLists.txt 2>/dev/null || true) | xargs -r -n1 dirname | xargs -r -n1 basename)
  if [ -n "$torch_pkgs" ]; then
    # shellcheck disable=SC2086
    skip=$(echo $torch_pkgs | tr '\n' ' ')
    # shellcheck disable=SC2206
    select=(--packages-skip $skip)
    echo "build.sh --sanitize: skipping packages that use libtorch: $skip" >&2
  fi
fi

if command -v ccache >/dev/null 2>&1; then
  export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
  # Relative paths and no working directory in the hash, so every clone shares one cache.
  export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"
  cmake_args+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

# Two cores: one package at a time, each with both cores (libtorch units need ~1.3 GB each).
export CMAKE_BUILD_PARALLEL_LEVEL="${CMAKE_BUILD_PARALLEL_LEVEL:-2}"
colcon --log-base "$logs" build --build-base "$build" --install-base "$install" \
  --executor sequential "${select[@]}" \
  --event-handlers console_cohesion- console_direct- console_start_end+ \
  --cmake-args "${cmake_args[@]}" -DBUILD_TESTING=ON "${extra[@]}"
