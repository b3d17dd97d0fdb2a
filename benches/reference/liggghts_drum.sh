#!/usr/bin/env bash
# Run in.drum with LIGGGHTS and print one line:
#   liggghts particles=<n> steps=<N> seconds=<s> us_per_particle_step=<x>
# seconds = LIGGGHTS' own "Loop time" of the timed run (the run after the TIMED_RUN_BEGIN marker):
# the N steps only, without the run setup, the deposition or the warm-up.
# Usage: liggghts_drum.sh [N] [extra -var pairs...]     (env LIGGGHTS: the binary, default: first found)
set -euo pipefail
cd "$(dirname "$0")"
N="${1:-2000}"; shift || true
BIN="${LIGGGHTS:-}"
if [ -z "$BIN" ]; then
  for b in liggghts lmp_serial lmp_auto lmp_mpi lmp; do
    if command -v "$b" >/dev/null 2>&1; then BIN="$b"; break; fi
  done
fi
[ -n "$BIN" ] || { echo "liggghts: no LIGGGHTS binary found (apt-get install -y liggghts)" >&2; exit 2; }
[ -f trough.stl ] && [ -f agitator.stl ] || python3 gen_stl.py >/dev/null
[ -f cloud.data ] || python3 gen_cloud.py >/dev/null
LOG=log.liggghts
# (not "-screen none": LIGGGHTS 3.8.0 then segfaults in InputMeshTri::meshtrifile, which prints to the screen)
"$BIN" -in in.drum -var NSTEPS "$N" "$@" -log "$LOG" > /dev/null
awk -v n="$N" '
  /^TIMED_RUN_BEGIN/ { t = 1 }
  t && /^ +[0-9]+ +[0-9]+ / { if (c0 == "") c0 = $4; c1 = $4 }
  t && /^Loop time of/ { sec = $4; for (i = 1; i <= NF; i++) if ($i == "with") atoms = $(i+1); t = 0; found = 1 }
  /^SETTLE steps=/ { split($2, a, "="); settle = a[2] }
  END {
    if (!found) { print "liggghts: no timed Loop time line in log.liggghts" > "/dev/stderr"; exit 3 }
    printf "liggghts-info settle_steps=%s timed_contacts_grain_grain=%d->%d log=log.liggghts\n", settle, c0 / 2, c1 / 2
    printf "liggghts particles=%d steps=%d seconds=%.4f us_per_particle_step=%.4f\n", atoms, n, sec, sec / (atoms * n) * 1e6
  }' "$LOG"
