#!/usr/bin/env bash
# Install alphanav into ./.venv (and, for the tests, the Debian packages they need), then run a job.
#
#   tools/bootstrap.sh run [ARGS]    the daemon (`alphanav run`); with no configuration: the built-in demo
#                                    (installs the package alone: what the demo needs)
#   tools/bootstrap.sh test [ARGS]   the whole test suite, as CI runs it (installs .[dev]; python -m
#                                    alphanav.tools.check: ARGS go to pytest, but for --quick: the edit-test
#                                    loop's subset, under 90 s; --burners N and --repeat N: see
#                                    tools/stress_check.sh and docs/testing.md)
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
# What each job needs, no more: the demo runs on the package's own dependencies (the simulator is part of it);
# the tests need the [dev] extra (pytest, the checkers, matplotlib for the paper's figures).
case "$job" in
    run) target=. ;;
    test) target='.[dev]' ;;
    *)
        echo "usage: tools/bootstrap.sh run|test [ARGS]" >&2
        exit 2
        ;;
esac
# Pinned versions (tools/constraints.txt) so that CI and every fresh machine build the same thing.
# --no-compile: byte-compiling every module of numpy, scipy and the rest was most of the install (pip took 77 s
# with it, 24 s without, from an empty venv on a loaded 2-core machine); Python compiles the modules a run
# imports when it first imports them (the demo then starts about 4 s later, once).
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-compile -c tools/constraints.txt \
    -e "$target"

case "$job" in
    run) exec .venv/bin/alphanav run "$@" ;;
    test) exec .venv/bin/python -m alphanav.tools.check "$@" ;;
esac
