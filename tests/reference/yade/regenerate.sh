#!/bin/sh
# Regenerate all Yade reference outputs (needs the Debian package yade 2023.02a: apt-get install yade).
cd "$(dirname "$0")" || exit 1
for s in r1_normal_load r2_pull_off r3_shear_break r4_rebond r5_sphere_on_wall r6_plate_drag \
         r7_free_fall r8_oblique_collision r9_two_sphere_gravity_wall r10_pwave; do
  yade -n -x "$s.py" | grep -E '=|^#' > "$s.out"
done
# r6 with the RotationEngine before the InteractionLoop (grist's order), keys r6b.*
ENGINE_FIRST=1 yade -n -x r6_plate_drag.py | grep -E '=|^#' > r6b_plate_drag_engine_first.out
