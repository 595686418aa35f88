#!/usr/bin/env bash
# Interleaved A/B rounds of two release binaries (/work/ab/terrane-base, /work/ab/terrane-head;
# base = the commit before the change measured, head = the change), one at a time; JSON per
# run in /work/ab/out.
set -euo pipefail
cd /work/ab/out
R=${ROUNDS:-5}
for r in $(seq 1 $R); do
  for who in base head; do
    B=/work/ab/terrane-$who
    $B bench lod --size 4097 --frames 300 --json > lod-$who-$r.json
    $B bench lod --size 4097 --frames 300 --mode sse --json > sse-$who-$r.json
    $B bench pick --size 1025 --rays 300000 --json > pick-$who-$r.json
    $B bench edit --size 4097 --count 300 --json > edit-$who-$r.json
    $B bench render --size 1025 --frames 60 --width 640 --height 360 --json > render-$who-$r.json
  done
done
echo ab-done
