#!/usr/bin/env bash
# The long test tier: validation runs of minutes each that the default suite (ctest, CI) leaves
# out to stay under 10 minutes on 2 cores. Builds into build-long/ with -DPX_LONG_TESTS=ON and runs
# the tests labelled "long" (validation_6b, validation_6c; docs/verification.md "Test tiers").
#   jobs/long_tests.sh [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cmake -S . -B build-long -DPX_LONG_TESTS=ON > /dev/null
cmake --build build-long -j"$(nproc)"
ctest --test-dir build-long -L long --output-on-failure "$@"
