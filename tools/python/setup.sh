#!/usr/bin/env bash
# Make (or bring up to date) tools/python/.venv with the packages of requirements.txt, which the
# Python side of the test suite uses. Idempotent and safe to run concurrently: the whole check
# and install runs under an exclusive lock on tools/python/.venv.lock, so two test binaries (or
# two test threads, or a user and a test) that ask at the same time make the venv once; the
# second waits and then finds it up to date.
#
# The venv is current when .venv/bin/python exists and .venv/.requirements.sha holds the SHA-256
# of requirements.txt (written last, only after pip succeeded: an interrupted install is redone).
#
# Environment: PYTHON (interpreter that makes the venv, default python3),
#              AEROPLANT_VENV (venv directory, default tools/python/.venv; used by the tests).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py="${PYTHON:-python3}"
venv="${AEROPLANT_VENV:-$here/.venv}"
req="$here/requirements.txt"
mkdir -p "$(dirname "$venv")"

# flock(1) is util-linux (on every Debian/Ubuntu/Fedora); the lock is released when fd 9 closes
# at exit, also on failure or SIGKILL.
exec 9>"$venv.lock"
if ! flock -w 1800 9; then
  echo "setup.sh: timed out after 1800 s waiting for the lock $venv.lock" >&2
  exit 1
fi

stamp="$venv/.requirements.sha"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "python venv ready: $venv" >&2
  exit 0
fi

start=$(date +%s)
if [ ! -x "$venv/bin/python" ]; then
  echo "setup.sh: making the Python venv $venv (first run; needs PyPI, about a minute on 2 cores)" >&2
  # Records each creation, so a test can count that concurrent callers made the venv once.
  echo "created $(date -u +%FT%TZ) by pid $$" >>"$venv.log"
  if ! "$py" -m venv "$venv"; then
    echo "setup.sh: '$py -m venv $venv' failed (Debian/Ubuntu: install python3-venv)" >&2
    exit 1
  fi
else
  echo "setup.sh: requirements.txt changed or the last install did not finish: updating $venv" >&2
fi
rm -f "$stamp"
# Only requirement lines (not comments or blanks) are installed; an empty list installs nothing.
if grep -qvE '^[[:space:]]*(#|$)' "$req"; then
  if ! "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"; then
    echo "setup.sh: pip could not install $req (is PyPI reachable?); run 'bash tools/python/setup.sh' again where it is" >&2
    exit 1
  fi
fi
echo "$want" >"$stamp"
echo "python venv ready: $venv (made in $(($(date +%s) - start)) s)" >&2
