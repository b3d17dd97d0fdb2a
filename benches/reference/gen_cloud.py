#!/usr/bin/env python3
"""The initial loose cloud shared by the Yade and LIGGGHTS decks (Python stdlib only).

    python3 gen_cloud.py [OUT_DIR]   # default: the folder of this script

Same recipe as grist's own generator (src/particles/generate.rs), with Python's RNG instead of ChaCha8,
so the cloud is statistically the same but not bit-identical to grist's:
  - a cubic lattice of spacing s = 1.15 * d_max (scene: lattice_spacing_factor 1.15) filling the drum from the bottom;
  - a site is kept if a sphere of r_max displaced by the largest jitter clears every wall and every agitator
    part at angle 0 (shaft, arms, blades);
  - the lowest 3713 sites are used; diameters uniform in [9, 11] mm; each centre jittered by at most
    (s - d_max)/2 per axis, so no two spheres overlap and none touches a wall.

Writes
  cloud.txt   one sphere per line: x y z r  [m]
  cloud.data  LIGGGHTS read_data file (atom_style granular: id type diameter density x y z), type 1 = grain
"""
import math
import os
import random
import sys

sys.dont_write_bytecode = True
import gen_stl as g  # noqa: E402

COUNT = 3713
D_MIN, D_MAX = 0.009, 0.011
DENSITY = 2092.0
SPACING_FACTOR = 1.15
SEED = 20240615
# simulation box of the LIGGGHTS deck (must enclose every mesh with a margin)
BOX = ((-0.010, g.L + 0.010), (-g.R - 0.010, g.R + 0.010), (-g.R - 0.010, g.H + 0.010))


def plate_gap(p, c, e1, h1, e2, h2):
    """Distance from p to the rectangle centre c, unit edges e1, e2, half-widths h1, h2."""
    d = g.sub(p, c)
    a = max(-h1, min(h1, g.dot(d, e1)))
    b = max(-h2, min(h2, g.dot(d, e2)))
    q = g.add(c, g.add(g.mul(e1, a), g.mul(e2, b)))
    r = g.sub(p, q)
    return math.sqrt(g.dot(r, r))


def agitator_plates():
    plates = []
    tilt = math.radians(g.TILT)
    ex = (1.0, 0.0, 0.0)
    for i in range(g.STATIONS):
        xi = (i + 0.5) * g.L / g.STATIONS
        for j in range(g.BLADES):
            phi = math.radians(g.PHI0 + i * g.DPHI + j * 360.0 / g.BLADES)
            er = (0.0, math.cos(phi), math.sin(phi))
            et = (0.0, -math.sin(phi), math.cos(phi))
            s = 1.0 if j % 2 == 0 else -1.0
            u = g.add(g.mul(ex, math.cos(tilt)), g.mul(et, s * math.sin(tilt)))
            c = (xi, 0.0, 0.0)
            arm_mid = 0.5 * (g.SHAFT_R + g.BLADE_RIN)
            plates.append((g.add(c, g.mul(er, arm_mid)), er, 0.5 * (g.BLADE_RIN - g.SHAFT_R), ex, 0.5 * g.ARM_W))
            blade_mid = 0.5 * (g.BLADE_RIN + g.BLADE_ROUT)
            plates.append((g.add(c, g.mul(er, blade_mid)), er, 0.5 * (g.BLADE_ROUT - g.BLADE_RIN), u, 0.5 * g.BLADE_W))
    return plates


def wall_gap(p):
    x, y, z = p
    side = g.R - math.hypot(y, z) if z <= 0.0 else g.R - abs(y)
    return min(side, g.H - z, x, g.L - x)


def generate():
    r_max = 0.5 * D_MAX
    s = SPACING_FACTOR * D_MAX
    jitter = 0.5 * (s - D_MAX) * 0.999
    clearance = r_max + jitter * math.sqrt(3.0)
    plates = agitator_plates()
    nx = int(math.floor((g.L - 2 * clearance) / s)) + 1
    ny = int(math.floor((2 * (g.R - clearance)) / s)) + 1
    nz = int(math.floor((g.H + g.R - 2 * clearance) / s)) + 1
    sites = []
    for k in range(nz):
        z = -g.R + clearance + k * s
        for j in range(ny):
            y = -g.R + clearance + j * s
            for i in range(nx):
                p = (clearance + i * s, y, z)
                if wall_gap(p) <= clearance or math.hypot(y, z) - g.SHAFT_R <= clearance:
                    continue
                if all(plate_gap(p, *pl) > clearance for pl in plates):
                    sites.append(p)
        if len(sites) >= COUNT:
            break
    if len(sites) < COUNT:
        raise SystemExit("only %d lattice sites fit, %d requested" % (len(sites), COUNT))
    sites = sites[:COUNT]
    sites.sort(key=lambda p: (math.floor(p[0] / (4 * s)), round(p[2] / s), round(p[1] / s), p[0]))
    rng = random.Random(SEED)
    radii = [0.5 * rng.uniform(D_MIN, D_MAX) for _ in range(COUNT)]
    cloud = []
    for p, r in zip(sites, radii):
        d = (rng.uniform(-jitter, jitter), rng.uniform(-jitter, jitter), rng.uniform(-jitter, jitter))
        cloud.append((g.add(p, d), r))
    return cloud


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    os.makedirs(out, exist_ok=True)
    cloud = generate()
    with open(os.path.join(out, "cloud.txt"), "w") as f:
        f.write("# x y z r [m]; %d spheres, lattice 1.15 d_max, seed %d\n" % (len(cloud), SEED))
        for (x, y, z), r in cloud:
            f.write("%.9e %.9e %.9e %.9e\n" % (x, y, z, r))
    with open(os.path.join(out, "cloud.data"), "w") as f:
        f.write("LIGGGHTS data file: drum_15pct initial cloud (gen_cloud.py)\n\n")
        f.write("%d atoms\n2 atom types\n\n" % len(cloud))
        for (lo, hi), ax in zip(BOX, "xyz"):
            f.write("%.6f %.6f %slo %shi\n" % (lo, hi, ax, ax))
        f.write("\nAtoms\n\n")
        for n, ((x, y, z), r) in enumerate(cloud, 1):
            f.write("%d 1 %.9e %.3f %.9e %.9e %.9e\n" % (n, 2 * r, DENSITY, x, y, z))
    zmax = max(p[2] + r for p, r in cloud)
    print("wrote cloud.txt and cloud.data in %s: %d spheres, top of cloud z = %.4f m" % (out, len(cloud), zmax))


if __name__ == "__main__":
    main()
