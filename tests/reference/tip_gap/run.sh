#!/usr/bin/env bash
# Tip-gap sensitivity of the drum's power (not in CI): the paper gives the trough (250 mm wide) and the
# blades (20 mm high) but not their distance from the shaft, so the 7 mm tip gap of scenes/drum_15pct.ron
# is a choice. This runs the same scene with the blades moved out or in (both radii shifted: the blades
# stay 20 mm high), each gap with its own deposited bed, all speeds, 3 revolutions measured.
#
#   tests/reference/tip_gap/run.sh OUT [GAP_MM ...]      (default gaps: 5 7 9 12)
#
# Writes OUT/gap_<mm>mm/{scene.ron,power.csv,report.json,run.txt} and prints one line per gap and speed.
set -euo pipefail
out=${1:?usage: run.sh OUT [GAP_MM ...]}; shift
gaps=("${@:-5 7 9 12}"); gaps=(${gaps[@]})
root=$(cd "$(dirname "$0")/../../.." && pwd)
bin="$root/target/release/grist"
[ -x "$bin" ] || (cd "$root" && cargo build --release)
mkdir -p "$out"
for g in "${gaps[@]}"; do
  d="$out/gap_${g}mm"; mkdir -p "$d"
  # trough radius 125 mm; blades 20 mm high, outer edge at 125 − gap
  outer=$(python3 -c "print(f'{0.125 - $g/1000:.4f}')"); inner=$(python3 -c "print(f'{0.125 - $g/1000 - 0.020:.4f}')")
  sed -e "s/blade_inner_radius_m: 0.098, .*/blade_inner_radius_m: $inner,/" \
      -e "s/blade_outer_radius_m: 0.118, .*/blade_outer_radius_m: $outer,         \/\/ $g mm tip gap (tests\/reference\/tip_gap)/" \
      -e "s/name: \"drum_15pct\",/name: \"drum_15pct_gap${g}mm\",/" \
      -e "s/max_overlap_ratio: 0.5,/max_overlap_ratio: 0.7,/" \
      "$root/scenes/drum_15pct.ron" > "$d/scene.ron"
  grep -q "blade_outer_radius_m: $outer" "$d/scene.ron" || { echo "gap $g: scene edit failed" >&2; exit 1; }
  ( cd "$root" && /usr/bin/time -f "wall %e s" "$bin" run "$d/scene.ron" --measure-revs 3 --quiet --out "$d" ) > "$d/run.txt" 2>&1
  echo "== gap $g mm (blades $inner–$outer m)"; grep -E "^ *[0-9.]+ \|" "$d/run.txt"; grep -E "^wall" "$d/run.txt"
done
