#!/usr/bin/env bash
# Install alphanav into ./.venv (and, for the tests, the Debian packages they need), then run a job.
#
#   tools/bootstrap.sh run [ARGS]    the daemon (`alphanav run`); with no configuration: the built-in demo
#   tools/bootstrap.sh test [ARGS]   the whole test suite, as CI runs it (python -m alphanav.tools.check: ARGS
#                                    go to pytest, but for --quick: the edit-test loop's subset, under 90 s;
#                                    --burners N and --repeat N: see tools/stress_check.sh and docs/testing.md)
#
# Idempotent: a second call reuses the virtual environment and installs only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

job=${1:-}
[ $# -gt 0 ] && shift

python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
# Pinned versions (tools/constraints.txt) so that CI and every fresh machine build the same thing.
.venv/bin/python -m pip install --quiet --disable-pip-version-check -c tools/constraints.txt -e '.[dev]'

case "$job" in
    run)
        exec .venv/bin/alphanav run "$@"
        ;;
    test)
        exec .venv/bin/python -m alphanav.tools.check "$@"
        ;;
    *)
        echo "usage: tools/bootstrap.sh run|test [ARGS]" >&2
        exit 2
        ;;
esac
