#!/usr/bin/env python3
"""Write the drum of scenes/drum_15pct.ron as ASCII STL files (Python stdlib only).

    python3 gen_stl.py [OUT_DIR]     # default: the folder of this script

Files written:
  trough.stl    half-cylinder (z <= 0), side walls y = +-R (0 <= z <= H), cover z = H, end walls x = 0 and x = L
  agitator.stl  shaft (16-sided prism along x, full length, cut in NX pieces), 22 arms and 22 blades (two triangles each), at angle 0

Geometry (x along the axis, z up, all numbers from scenes/drum_15pct.ron):
  station i (0..10) at x_i = (i + 1/2) L / 11; blade j (0, 1) at phi = 45 deg + i 90 deg + j 180 deg,
  e_r = (0, cos phi, sin phi), e_t = (0, -sin phi, cos phi);
  blade: e_r over [0.098, 0.118] m  x  u = cos10 e_x + s sin10 e_t over 0.050 m centred on x_i (s = +1 for j = 0, -1 for j = 1);
  arm:   e_r over [0.015, 0.098] m  x  e_x over 0.010 m.
The curved and flat walls are also cut into NX pieces along x so that no triangle is a 756 mm sliver
(long slivers make huge bounding boxes for Yade's collider and LIGGGHTS' mesh neighbour lists).
"""
import math
import os
import sys

L = 0.756           # drum length [m]
R = 0.125           # trough radius = half-width [m]
H = 0.150           # cover height above the axis [m]
N_ARC = 64          # segments on the half-cylinder
NX = 12             # pieces along x for the trough, side walls and cover
NZ_SIDE = 3         # pieces along z on each side wall
NY_COVER = 4        # pieces along y on the cover

SHAFT_R = 0.015
SHAFT_SIDES = 16
STATIONS = 11
BLADES = 2
PHI0, DPHI = 45.0, 90.0
BLADE_RIN, BLADE_ROUT, BLADE_W = 0.098, 0.118, 0.050
TILT = 10.0
ARM_W = 0.010


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def unit(a):
    n = math.sqrt(dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


class Mesh:
    def __init__(self, name):
        self.name = name
        self.tris = []

    def tri(self, a, b, c, inward=None):
        """Add a triangle; if `inward` (a point) is given, orient the normal towards it."""
        n = cross(sub(b, a), sub(c, a))
        area2 = math.sqrt(dot(n, n))
        if area2 < 1e-14:
            raise ValueError("degenerate triangle %r %r %r" % (a, b, c))
        if inward is not None and dot(n, sub(inward, a)) < 0:
            b, c = c, b
        self.tris.append((a, b, c))

    def quad(self, a, b, c, d, inward=None):
        """Quad a-b-c-d (in order around its edge) as two triangles."""
        self.tri(a, b, c, inward)
        self.tri(a, c, d, inward)

    def write(self, path):
        with open(path, "w") as f:
            f.write("solid %s\n" % self.name)
            for a, b, c in self.tris:
                n = unit(cross(sub(b, a), sub(c, a)))
                f.write("  facet normal %.9e %.9e %.9e\n    outer loop\n" % n)
                for v in (a, b, c):
                    f.write("      vertex %.9e %.9e %.9e\n" % v)
                f.write("    endloop\n  endfacet\n")
            f.write("endsolid %s\n" % self.name)


def trough():
    m = Mesh("trough")
    inside = (L / 2, 0.0, 0.0)
    xs = [L * k / NX for k in range(NX + 1)]
    # half-cylinder: angle theta from pi (y = -R) to 2 pi (y = +R) through 3 pi / 2 (bottom)
    arc = []
    for k in range(N_ARC + 1):
        th = math.pi + math.pi * k / N_ARC
        arc.append((R * math.cos(th), R * math.sin(th)))
    arc[0] = (-R, 0.0)
    arc[-1] = (R, 0.0)
    for k in range(N_ARC):
        (y0, z0), (y1, z1) = arc[k], arc[k + 1]
        for i in range(NX):
            m.quad((xs[i], y0, z0), (xs[i + 1], y0, z0), (xs[i + 1], y1, z1), (xs[i], y1, z1), inside)
    # side walls y = -R and y = +R, 0 <= z <= H
    zs = [H * k / NZ_SIDE for k in range(NZ_SIDE + 1)]
    for y in (-R, R):
        for i in range(NX):
            for k in range(NZ_SIDE):
                m.quad((xs[i], y, zs[k]), (xs[i + 1], y, zs[k]), (xs[i + 1], y, zs[k + 1]), (xs[i], y, zs[k + 1]), inside)
    # cover z = H
    ys = [-R + 2 * R * k / NY_COVER for k in range(NY_COVER + 1)]
    for i in range(NX):
        for k in range(NY_COVER):
            m.quad((xs[i], ys[k], H), (xs[i + 1], ys[k], H), (xs[i + 1], ys[k + 1], H), (xs[i], ys[k + 1], H), inside)
    # end walls: the U outline (arc, then the two top corners) is convex; fan from an interior point
    outline = list(arc) + [(R, H), (-R, H)]
    c = (0.0, 0.3 * H)
    for x in (0.0, L):
        for k in range(len(outline)):
            p, q = outline[k], outline[(k + 1) % len(outline)]
            m.tri((x, c[0], c[1]), (x, p[0], p[1]), (x, q[0], q[1]), inside)
    return m


def agitator():
    m = Mesh("agitator")
    # shaft: open prism (the end walls close it), vertices on the radius
    for k in range(SHAFT_SIDES):
        a0 = 2 * math.pi * k / SHAFT_SIDES
        a1 = 2 * math.pi * (k + 1) / SHAFT_SIDES
        p0 = (SHAFT_R * math.cos(a0), SHAFT_R * math.sin(a0))
        p1 = (SHAFT_R * math.cos(a1), SHAFT_R * math.sin(a1))
        outward = (L / 2, 2 * (p0[0] + p1[0]), 2 * (p0[1] + p1[1]))
        for i in range(NX):
            x0, x1 = L * i / NX, L * (i + 1) / NX
            m.quad((x0, p0[0], p0[1]), (x1, p0[0], p0[1]), (x1, p1[0], p1[1]), (x0, p1[0], p1[1]), outward)
    tilt = math.radians(TILT)
    ex = (1.0, 0.0, 0.0)
    for i in range(STATIONS):
        xi = (i + 0.5) * L / STATIONS
        for j in range(BLADES):
            phi = math.radians(PHI0 + i * DPHI + j * 360.0 / BLADES)
            er = (0.0, math.cos(phi), math.sin(phi))
            et = (0.0, -math.sin(phi), math.cos(phi))
            s = 1.0 if j % 2 == 0 else -1.0
            u = add(mul(ex, math.cos(tilt)), mul(et, s * math.sin(tilt)))
            c = (xi, 0.0, 0.0)
            # arm: e_r over [SHAFT_R, BLADE_RIN], e_x over ARM_W
            a_in, a_out = add(c, mul(er, SHAFT_R)), add(c, mul(er, BLADE_RIN))
            h = mul(ex, ARM_W / 2)
            m.quad(sub(a_in, h), add(a_in, h), add(a_out, h), sub(a_out, h))
            # blade: e_r over [BLADE_RIN, BLADE_ROUT], u over BLADE_W
            b_in, b_out = add(c, mul(er, BLADE_RIN)), add(c, mul(er, BLADE_ROUT))
            w = mul(u, BLADE_W / 2)
            m.quad(sub(b_in, w), add(b_in, w), add(b_out, w), sub(b_out, w))
    return m


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    os.makedirs(out, exist_ok=True)
    for mesh in (trough(), agitator()):
        path = os.path.join(out, mesh.name + ".stl")
        mesh.write(path)
        print("wrote %s (%d triangles)" % (path, len(mesh.tris)))


if __name__ == "__main__":
    main()
