#!/usr/bin/env bash
# The README's test command: install what is missing, build the workspace, run every test.
#
#   ./scripts/test.sh              setup, format check, colcon build (RelWithDebInfo), colcon test
#   ./scripts/test.sh --sanitize   the same for the packages without libtorch, under ASan + UBSan,
#                                  in build-asan/ and install-asan/
#   ./scripts/test.sh --slow       also run the tests labelled "slow" (skipped by default)
#
# The last line is "N passed, N failed[, N skipped]". Exit status is non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/.."

sanitize=0
slow=0
for arg in "$@"; do
  case "$arg" in
    --sanitize) sanitize=1 ;;
    --slow) slow=1 ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;  # the header comment
    *) echo "test.sh: unknown option '$arg' (see --help)" >&2; exit 2 ;;
  esac
done

summary_and_exit() {  # $1 = status of the steps before the test run
  local status=$1 base=$2
  local line tests errors failures skipped passed failed
  line=$(colcon test-result --test-result-base "$base" 2>/dev/null | grep -E '^Summary:' | tail -n 1)
  # colcon writes "Summary: 46 tests, 0 errors, 1 failure, 0 skipped" (singular for 1).
  tests=$(sed -nE 's/.*Summary: ([0-9]+) tests?.*/\1/p' <<<"$line")
  errors=$(sed -nE 's/.* ([0-9]+) errors?.*/\1/p' <<<"$line")
  failures=$(sed -nE 's/.* ([0-9]+) failures?.*/\1/p' <<<"$line")
  skipped=$(sed -nE 's/.* ([0-9]+) skipped.*/\1/p' <<<"$line")
  tests=${tests:-0}; errors=${errors:-0}; failures=${failures:-0}; skipped=${skipped:-0}
  failed=$((errors + failures))
  passed=$((tests - failed - skipped))
  if [ "$status" -ne 0 ] && [ "$failed" -eq 0 ]; then failed=1; fi  # a build or check failed
  if [ "$tests" -eq 0 ] && [ "$status" -eq 0 ]; then
    echo "test.sh: no test ran" >&2
    failed=1
  fi
  echo "$passed passed, $failed failed, $skipped skipped"
  [ "$failed" -eq 0 ]
  exit $?
}

./scripts/setup.sh || { echo "0 passed, 1 failed"; exit 1; }

status=0
mode=()
if [ "$sanitize" -eq 1 ]; then
  mode=(--sanitize)
  # new_delete_type_mismatch=0: Debian's libfastrtps 2.9.1 deletes its statistics writers through
  # a base class of another size (inside the library, at every DataWriter deletion).
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:new_delete_type_mismatch=0"
  export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
else
  ./scripts/format.sh --check || status=1
fi
read -r build install logs < <(./scripts/build.sh "${mode[@]}" --print-dirs)
./scripts/build.sh "${mode[@]}" || { echo "test.sh: build failed" >&2; status=1; }

if [ "$status" -eq 0 ] || [ -d "$build" ]; then
  ctest_args=(--output-on-failure)
  [ "$slow" -eq 1 ] || ctest_args+=(-LE slow)
  rm -rf "$build"/*/test_results
  # Shared-memory ports and segments left by killed DDS processes (the bridge's tests kill peers).
  if command -v fastdds >/dev/null 2>&1; then fastdds shm clean >/dev/null 2>&1 || true; fi
  # Test what was built (under --sanitize, the libtorch packages were not).
  built=()
  for d in "$build"/*/; do
    [ -f "$d/CTestTestfile.cmake" ] && built+=("$(basename "$d")")
  done
  # One package at a time: the bridge's two-process tests check watchdog reaction times.
  colcon --log-base "$logs" test --build-base "$build" --install-base "$install" --packages-select "${built[@]}" \
    --executor sequential \
    --return-code-on-test-failure --ctest-args "${ctest_args[@]}" \
    --event-handlers console_cohesion- console_direct- console_start_end+ || status=1
  colcon test-result --test-result-base "$build" --verbose || status=1
fi
summary_and_exit "$status" "$build"
