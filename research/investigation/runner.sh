#!/bin/bash
# Persistent serial job runner: runs each line "NAME JSON" of jobs.txt whose data/rmap_NAME.json
# does not exist yet, one at a time.  Stops when the file STOP exists.
cd "$(dirname "$0")"; mkdir -p data logs figures
while [ ! -f STOP ]; do
  job=""
  while read -r name spec; do
    [ -z "$name" ] && continue
    [ -f data/rmap_${name}.json ] && continue
    [ -f logs/rmap_${name}.failed ] && continue
    job="$name"; jspec="$spec"; break
  done < jobs.txt
  if [ -z "$job" ]; then sleep 3; continue; fi
  python rmap.py "$job" "$jspec" > logs/rmap_${job}.log 2>&1 || touch logs/rmap_${job}.failed
done
