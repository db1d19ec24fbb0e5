#!/bin/sh
# fresh_eval.sh ROOT SUITE METHODS OUT: `tacman-drake eval` of the checkout at ROOT into a fresh
# records file OUT (removed first, so that nothing is resumed), $WORKERS workers (default 1), no
# progress: a whole suite as one command to time, e.g. before/after a change, in turn:
#   git worktree add /tmp/before REV
#   for i in 1 2 3; do
#     /usr/bin/time -f "after %e s" analysis/fresh_eval.sh . smoke servo /tmp/A.jsonl
#     /usr/bin/time -f "before %e s" analysis/fresh_eval.sh /tmp/before smoke servo /tmp/B.jsonl
#   done
set -e
[ $# -eq 4 ] || { echo "usage: fresh_eval.sh ROOT SUITE METHODS OUT" >&2; exit 2; }
root=$(cd "$1" && pwd)
case "$4" in /*) out=$4 ;; *) out=$(pwd)/$4 ;; esac
rm -f "$out"
cd "$root"
PYTHONPATH="$root" exec "${PYTHON:-python}" -m tacman_drake.cli eval --suite "$2" --methods "$3" \
    --workers "${WORKERS:-1}" --out "$out" --quiet
