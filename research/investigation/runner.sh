#!/bin/bash
# Serial job runner: runs each line "NAME JSON" of the jobs file (default jobs.txt) whose
# data/rmap_NAME.json does not exist yet, one at a time, with rmap.py (which dispatches the
# ramp_* and roll_* jobs to ramp.py and rollmode.py); exits when none is left.
# Stops after the current job when the file STOP exists. Outputs go to $INVESTIGATION_OUT
# (default: this folder): data/, logs/.
#   ./runner.sh [JOBS_FILE]
here="$(cd "$(dirname "$0")" && pwd)"
jobs="$(realpath "${1:-$here/jobs.txt}")"
out="${INVESTIGATION_OUT:-$here}"
mkdir -p "$out/data" "$out/logs" "$out/figures"
while [ ! -f "$out/STOP" ]; do
  job=""
  while read -r name spec; do
    [ -z "$name" ] && continue
    [ -f "$out/data/rmap_${name}.json" ] && continue
    [ -f "$out/logs/rmap_${name}.failed" ] && continue
    job="$name"; jspec="$spec"; break
  done < "$jobs"
  [ -z "$job" ] && exit 0
  python "$here/rmap.py" "$job" "$jspec" > "$out/logs/rmap_${job}.log" 2>&1 || touch "$out/logs/rmap_${job}.failed"
done
