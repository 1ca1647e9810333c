#!/usr/bin/env bash
# The whole test suite (tools/bootstrap.sh test) 3 times in a row with two CPU-burning processes beside it: the
# proof that no test depends on the machine's speed (issue 16). Stops at the first failing run; extra arguments
# go to pytest. Takes three full runs' time, and more on a machine two burners slow down.
#
#   tools/stress_check.sh            # ~3x the suite; prints "== all 3 runs passed in ... s" at the end
set -euo pipefail
cd "$(dirname "$0")/.."
exec ./tools/bootstrap.sh test --burners 2 --repeat 3 "$@"
