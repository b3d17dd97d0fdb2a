#!/usr/bin/env bash
# Twin experiments on the paper's full drum (scenes/drum_15pct.ron), the same set CI runs on the small
# scene (tests/discovery.rs). Not part of CI: ~1 h on 2 cores from an empty cache, minutes when the
# signature runs of `grist discover scenes/drum_15pct.ron` are already cached.
# Usage: tests/reference/full_drum_twins.sh OUT_DIR [GRIST] [NAME ...]   (NAME: run only these experiments)
# RUN_FLAGS="--spinup-revs 0.5 --measure-revs 3" passes run-length flags to both `twin` and `discover`
# (the default is the scene's 0.5 + 1 rev); TWIN_FLAGS passes flags to `twin` only (e.g. `--speeds`);
# SCENE runs the set on another scene (default scenes/drum_15pct.ron).
set -euo pipefail
out=${1:?usage: full_drum_twins.sh OUT_DIR [GRIST]}
grist=${2:-target/release/grist}
scene=${SCENE:-scenes/drum_15pct.ron}
mkdir -p "$out"
only=("${@:3}")
read -r -a run_flags <<< "${RUN_FLAGS:-}"
read -r -a twin_flags <<< "${TWIN_FLAGS:-}"
run() { # name, hide, extra discover flags...
  local name=$1 hide=$2; shift 2
  if [ ${#only[@]} -gt 0 ] && [[ ! " ${only[*]} " =~ " $name " ]]; then return; fi
  echo "== $name: hide '$hide' $*"
  local t0=$SECONDS
  "$grist" twin "$scene" --hide "$hide" --noise 0.03 --seed 11 "${run_flags[@]}" "${twin_flags[@]}" --out "$out/$name/twin" > "$out/$name/twin.log" 2>&1
  "$grist" discover "$scene" --measured "$out/$name/twin/measured.csv" --out "$out/$name/discover" "${run_flags[@]}" "$@" > "$out/$name/discover.log" 2>&1
  grep -E "^verdict|mean \|rel. error\|: baseline" "$out/$name/discover.log"
  echo "   ($((SECONDS - t0)) s)"
}
for n in density rolling restitution restitution_strong capillary capillary_strong wall drive none removed pair; do mkdir -p "$out/$n"; done
run density      density_scale=2.0
run rolling      rolling_resistance=0.2
run restitution  restitution=0.7
run restitution_strong restitution=0.3        # 0.7 makes no clear gap on the full drum
run capillary    capillary_cohesion=60
run capillary_strong capillary_cohesion=100   # nor does Bo = 60
run wall         wall_friction=0.15
run drive        drive_losses=8
run none         ''
run removed      density_scale=2.0 --effects rolling_resistance,restitution,capillary_cohesion,wall_friction,drive_losses
run pair         density_scale=2.2,drive_losses=15
