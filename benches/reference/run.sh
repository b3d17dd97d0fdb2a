#!/usr/bin/env bash
# Speed comparison on the drum_15pct scene: grist vs Yade 2023.02a vs LIGGGHTS 3.8.0, single-threaded,
# run alternately (grist, yade, liggghts) R times for the same N timed steps. Not part of CI.
# grist's bench also times its 2-thread step in the same run ("grist_2t"): the ratios against it say what
# the machine's two cores give grist against Yade's and LIGGGHTS' one.
#
#   benches/reference/run.sh [N] [R]        (defaults N=2000, R=2; or env N, R)
#   GRIST=/path/to/grist benches/reference/run.sh 1000 1
#
# GRIST: the grist binary (default ../../target/release/grist, relative to this folder). grist runs from the
# repository root, so it finds the deposited bed in .grist_cache there (the first run deposits it: minutes).
# Yade and LIGGGHTS are installed with apt-get when missing; an engine that cannot be installed is skipped.
# Raw logs go to benches/reference/logs/.
set -uo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
N="${1:-${N:-2000}}"
R="${2:-${R:-2}}"
if [ -n "${GRIST:-}" ]; then
  GRIST="$(realpath -m "$GRIST")"
else
  GRIST="$(realpath -m "$HERE/../../target/release/grist")"
fi
LOGS="$HERE/logs"
mkdir -p "$LOGS"
RESULTS="$LOGS/results.txt"
: > "$RESULTS"

apt_updated=0
ensure() { # ensure <command> <apt package>
  command -v "$1" >/dev/null 2>&1 && return 0
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    if [ $apt_updated = 0 ]; then apt-get update -qq >"$LOGS/apt.log" 2>&1; apt_updated=1; fi
    echo "installing $2 with apt-get ..."
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$2" >>"$LOGS/apt.log" 2>&1
  fi
  command -v "$1" >/dev/null 2>&1
}
have_grist=1; have_yade=1; have_liggghts=1
[ -x "$GRIST" ] || { echo "grist: no executable at $GRIST (set GRIST)"; have_grist=0; }
ensure yade yade || { echo "yade: not available (apt-get install yade failed, see logs/apt.log)"; have_yade=0; }
LIGGGHTS_BIN=""
for b in liggghts lmp_serial lmp_auto; do command -v "$b" >/dev/null 2>&1 && { LIGGGHTS_BIN="$b"; break; }; done
if [ -z "$LIGGGHTS_BIN" ]; then
  if ensure liggghts liggghts; then LIGGGHTS_BIN=liggghts; else echo "liggghts: not available (apt-get install liggghts failed, see logs/apt.log)"; have_liggghts=0; fi
fi

echo "# drum_15pct speed comparison: N=$N timed steps per run, R=$R rounds, single-threaded, $(date -u +%Y-%m-%dT%H:%M:%SZ)"
echo "# host: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# grist: $GRIST ($("$GRIST" --version 2>/dev/null || echo '?'))"
[ $have_yade = 1 ] && echo "# yade: $(yade --version 2>/dev/null | grep -m1 -i 'yade version' || echo '?')"
[ $have_liggghts = 1 ] && echo "# liggghts: $LIGGGHTS_BIN ($(dpkg-query -W -f='${Version}' liggghts 2>/dev/null || echo '?'))"

(cd "$HERE" && python3 gen_stl.py >/dev/null && python3 gen_cloud.py >/dev/null) || { echo "generating the STL/cloud failed"; exit 1; }

for r in $(seq 1 "$R"); do
  if [ $have_grist = 1 ]; then
    log="$LOGS/grist_$r.log"
    (cd "$ROOT" && "$GRIST" bench scenes/drum_15pct.ron --threads 1,2 --steps "$N" --repeat 1) >"$log" 2>&1
    line=$(python3 - "$log" "$N" <<'PY'
import re, sys
txt = open(sys.argv[1]).read(); n_steps = int(sys.argv[2])
p = re.search(r"^(\d+) particles, (\d+) steps", txt, re.M)
for threads, name in ((1, "grist"), (2, "grist_2t")):
    m = re.search(r"threads %d: ([0-9.eE+-]+) s, ([0-9.eE+-]+) M particle-steps/s" % threads, txt)
    if m and p:
        sec, n = float(m.group(1)), int(p.group(1))
        print("%s particles=%d steps=%d seconds=%.4f us_per_particle_step=%.4f" % (name, n, n_steps, sec, sec / (n * n_steps) * 1e6))
PY
)
    if [ -n "$line" ]; then echo "$line"; echo "$line" | sed "s/^/$r /" >>"$RESULTS"; else echo "grist run $r failed:"; tail -5 "$log"; fi
  fi
  if [ $have_yade = 1 ]; then
    log="$LOGS/yade_$r.log"
    (cd "$HERE" && BENCH_STEPS="$N" yade -j1 -n -x yade_drum.py) >"$log" 2>&1
    grep '^yade-info' "$log"
    line=$(grep '^yade particles=' "$log" | tail -1)
    if [ -n "$line" ]; then echo "$line"; echo "$r $line" >>"$RESULTS"; else echo "yade run $r failed:"; tail -5 "$log"; fi
  fi
  if [ $have_liggghts = 1 ]; then
    log="$LOGS/liggghts_$r.log"
    LIGGGHTS="$LIGGGHTS_BIN" "$HERE/liggghts_drum.sh" "$N" >"$log" 2>&1
    cp -f "$HERE/log.liggghts" "$LOGS/log.liggghts_$r" 2>/dev/null
    grep '^liggghts-info' "$log"
    line=$(grep '^liggghts particles=' "$log" | tail -1)
    if [ -n "$line" ]; then echo "$line"; echo "$r $line" >>"$RESULTS"; else echo "liggghts run $r failed:"; tail -5 "$log"; fi
  fi
done

python3 - "$RESULTS" <<'PY'
import re, sys
runs = {}
for line in open(sys.argv[1]):
    m = re.match(r"(\d+) (\w+) particles=(\d+) steps=(\d+) seconds=([0-9.]+) us_per_particle_step=([0-9.]+)", line)
    if m:
        runs.setdefault(m.group(2), []).append((int(m.group(1)), int(m.group(3)), int(m.group(4)), float(m.group(6))))
order = [e for e in ("grist", "grist_2t", "yade", "liggghts") if e in runs]
print()
print("%-9s %9s %7s %30s %9s %9s" % ("engine", "particles", "steps", "us/particle-step (each round)", "best", "median"))
best = {}
for e in order:
    us = [u for _, _, _, u in runs[e]]
    s = sorted(us); med = s[len(s) // 2] if len(s) % 2 else 0.5 * (s[len(s) // 2 - 1] + s[len(s) // 2])
    best[e] = min(us)
    print("%-9s %9d %7d %30s %9.4f %9.4f" % (e, runs[e][0][1], runs[e][0][2], " ".join("%.4f" % u for u in us), best[e], med))
for ref in ("grist", "grist_2t"):
    if ref not in best:
        continue
    print()
    for e in (e for e in order if not e.startswith("grist")):
        per_round = {r: u for r, _, _, u in runs[e]}
        g = {r: u for r, _, _, u in runs[ref]}
        rr = ["%.2f" % (per_round[r] / g[r]) for r in sorted(per_round) if r in g]
        print("%s/%s: %.2f (best/best); per round: %s" % (e, ref, best[e] / best[ref], " ".join(rr)))
PY
