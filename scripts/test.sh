#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs the test suite through CTest.
#   scripts/test.sh            default suite: everything but label long (~15 min on 2 cores)
#   scripts/test.sh -L unit    any ctest arguments pass through
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --test
scripts/build.sh
cd build
if [[ $# -eq 0 ]]; then set -- -LE long; fi
ctest --output-on-failure "$@"
