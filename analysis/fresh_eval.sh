#!/bin/sh
# fresh_eval.sh ROOT SUITE METHODS OUT: `tacman-drake eval` of the checkout at ROOT into a fresh
# records file OUT (removed first, so that nothing is resumed), one worker, no progress: a whole
# suite as one command for farm-bench to time, e.g. before/after a change:
#   git worktree add /tmp/before REV
#   farm-bench -n 3 --warmup 0 --vs "analysis/fresh_eval.sh /tmp/before smoke servo /tmp/B.jsonl" \
#       -- analysis/fresh_eval.sh . smoke servo /tmp/A.jsonl
set -e
[ $# -eq 4 ] || { echo "usage: fresh_eval.sh ROOT SUITE METHODS OUT" >&2; exit 2; }
root=$(cd "$1" && pwd)
case "$4" in /*) out=$4 ;; *) out=$(pwd)/$4 ;; esac
rm -f "$out"
cd "$root"
PYTHONPATH="$root" exec "${PYTHON:-python}" -m tacman_drake.cli eval --suite "$2" --methods "$3" \
    --workers 1 --out "$out" --quiet
