#!/usr/bin/env python3
"""Slice STL + cloud for Yade, equivalent to scenes/drum_slice.ron (Python stdlib only).

    python3 gen_slice.py OUT_DIR [--stations 2] [--count 675] [--blade-rout 0.118] [--nx 2] [--narc 64]

Reuses benches/reference/gen_stl.py and gen_cloud.py unchanged: their module constants are overridden here
before the generators run, so their default output is untouched.
  --stations  blade stations (slice length L = stations * 0.756 / 11)
  --count     grains (675 = 3713 * 2/11)
  --blade-rout blade tip radius [m] (0.118: 7 mm tip gap; 0.110: 15 mm)
  --nx        trough/shaft pieces along x (2 gives 69 mm pieces, like the full drum's 12 over 756 mm)
  --narc      segments of the half-cylinder (64 as in the full drum)
Writes OUT_DIR/trough.stl, agitator.stl, cloud.txt, cloud.data.
"""
import argparse
import os
import sys

sys.dont_write_bytecode = True
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "..", "benches", "reference"))
import gen_stl as g  # noqa: E402
import gen_cloud as c  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--stations", type=int, default=2)
ap.add_argument("--count", type=int, default=675)
ap.add_argument("--blade-rout", type=float, default=0.118)
ap.add_argument("--nx", type=int, default=2)
ap.add_argument("--narc", type=int, default=64)
a = ap.parse_args()

g.STATIONS = a.stations
g.L = 0.756 * a.stations / 11.0
g.NX = a.nx
g.N_ARC = a.narc
g.BLADE_ROUT = a.blade_rout
c.COUNT = a.count
c.BOX = ((-0.010, g.L + 0.010), (-g.R - 0.010, g.R + 0.010), (-g.R - 0.010, g.H + 0.010))
os.makedirs(a.out, exist_ok=True)
for mesh in (g.trough(), g.agitator()):
    p = os.path.join(a.out, mesh.name + ".stl")
    mesh.write(p)
    print("wrote %s (%d triangles)" % (p, len(mesh.tris)))
sys.argv = [sys.argv[0], a.out]
c.main()
print("L=%.9f stations=%d count=%d blade_rout=%g nx=%d narc=%d" % (g.L, g.STATIONS, c.COUNT, g.BLADE_ROUT, g.NX, g.N_ARC))
