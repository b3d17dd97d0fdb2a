#!/usr/bin/env python3
"""Engine-independent wedge census from sphere positions (stdlib only), used on grist VTK frames and inside Yade.

Overlaps are measured against the ANALYTIC geometry (cylinder R = 0.125 m, blades as rectangles at angle omega*t),
the same for both engines, so the numbers compare the grain positions, not the engines' contact detection.

    python3 wedge_metrics.py FRAMES_DIR SPEED [BLADE_ROUT] [STATIONS]   # grist --vtk folder (mix_<speed>.pvd)
prints: frames, mean wedged grains (blade and trough overlaps both > 1 % r), mean and max over frames of the
largest trough overlap / r and of the largest blade overlap / r among wedged grains.
"""
import math
import os
import re
import sys

R = 0.125


def plates(angle, rout=0.118, stations=2, L=None):
    L = L if L is not None else 0.756 * stations / 11.0
    out = []
    t = math.radians(10.0)
    for i in range(stations):
        xi = (i + 0.5) * L / stations
        for j in range(2):
            phi = math.radians(45.0 + i * 90.0 + j * 180.0) + angle
            er = (0.0, math.cos(phi), math.sin(phi))
            et = (0.0, -math.sin(phi), math.cos(phi))
            s = 1.0 if j == 0 else -1.0
            u = (math.cos(t), et[1] * s * math.sin(t), et[2] * s * math.sin(t))
            mid = 0.5 * (0.098 + rout)
            out.append(((xi, er[1] * mid, er[2] * mid), er, 0.5 * (rout - 0.098), u, 0.025))
    return out


def plate_gap(p, plate):
    c, e1, h1, e2, h2 = plate
    d = (p[0] - c[0], p[1] - c[1], p[2] - c[2])
    a = max(-h1, min(h1, d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2]))
    b = max(-h2, min(h2, d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2]))
    q = [c[k] + e1[k] * a + e2[k] * b for k in range(3)]
    return math.sqrt(sum((p[k] - q[k]) ** 2 for k in range(3)))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def plate_point(p, plate):
    c, e1, h1, e2, h2 = plate
    d = (p[0] - c[0], p[1] - c[1], p[2] - c[2])
    a = max(-h1, min(h1, d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2]))
    b = max(-h2, min(h2, d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2]))
    return [c[k] + e1[k] * a + e2[k] * b for k in range(3)]


def slip(v, w, x, c, wall_vel):
    """Tangential slip speed of the grain surface at contact point c against a wall moving at wall_vel there."""
    arm = (c[0] - x[0], c[1] - x[1], c[2] - x[2])
    wr = cross(w, arm)
    u = [v[k] + wr[k] - wall_vel[k] for k in range(3)]
    n = math.sqrt(sum(a * a for a in arm)) or 1.0
    un = sum(u[k] * arm[k] for k in range(3)) / n
    return math.sqrt(max(sum(a * a for a in u) - un * un, 0.0))


SLIP = []  # (trough slip, blade slip) of every wedged grain seen, when velocities are given
TN = []  # per census: estimated shaft torque of the blade contacts' NORMAL forces, kn*overlap along the geometric normal


def census(spheres, angle, rout=0.118, stations=2, vel=None, omega=0.0):
    """spheres: list of ((x, y, z), r). Returns (wedged count, max trough ov/r, max blade ov/r of wedged, n_trough>1%).
    With vel (list of (v, angVel)) the slip speeds of wedged grains are appended to SLIP."""
    pl = plates(angle, rout, stations)
    wedged = 0
    mt = 0.0
    mb = 0.0
    nt = 0
    tn = 0.0
    for k, ((x, y, z), r) in enumerate(spheres):
        if math.hypot(y, z) > 0.098 - r:  # normal-force torque of every blade/arm contact (kn = 2 E r, E = 20 MPa)
            for p in pl:
                g = plate_gap((x, y, z), p)
                if g < r:
                    q = plate_point((x, y, z), p)
                    f = [(2 * 20e6 * r) * (r - g) * ((x, y, z)[i] - q[i]) / g for i in range(3)]  # force on the grain
                    tn += -(q[1] * f[2] - q[2] * f[1])  # torque on the agitator about +x
        gt = R - math.hypot(y, z) if z <= 0 else R - abs(y)
        ot = (r - gt) / r
        mt = max(mt, ot)
        if ot <= 0.01:
            continue
        nt += 1
        if math.hypot(y, z) < 0.098 - r:
            continue
        gaps = [plate_gap((x, y, z), p) for p in pl]
        ob = (r - min(gaps)) / r
        if ob > 0.01:
            wedged += 1
            mb = max(mb, ob)
            if vel is not None:
                v, w = vel[k]
                rho = math.hypot(y, z)
                eo = (0.0, y / rho, z / rho) if z <= 0 else (0.0, 1.0 if y > 0 else -1.0, 0.0)
                ct = (x + r * eo[0], y + r * eo[1], z + r * eo[2])
                q = plate_point((x, y, z), pl[gaps.index(min(gaps))])
                SLIP.append((slip(v, w, (x, y, z), ct, (0, 0, 0)),
                             slip(v, w, (x, y, z), q, (0.0, -omega * q[2], omega * q[1]))))
    TN.append(tn)
    return wedged, mt, mb, nt


def read_vtu(path):
    txt = open(path).read()

    def arr(name):
        m = re.search(r'Name="%s"[^>]*>(.*?)</DataArray>' % name, txt, re.S)
        return [float(v) for v in m.group(1).split()]
    rad = arr("radius")
    vel = arr("velocity")
    av = arr("angular_velocity")
    m = re.search(r'<Points>.*?<DataArray[^>]*>(.*?)</DataArray>', txt, re.S)
    pts = [float(v) for v in m.group(1).split()]
    sp = [((pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]), rad[k]) for k in range(len(rad))]
    vv = [((vel[3 * k], vel[3 * k + 1], vel[3 * k + 2]), (av[3 * k], av[3 * k + 1], av[3 * k + 2])) for k in range(len(rad))]
    return sp, vv


def main():
    d, speed = sys.argv[1], float(sys.argv[2])
    rout = float(sys.argv[3]) if len(sys.argv) > 3 else 0.118
    stations = int(sys.argv[4]) if len(sys.argv) > 4 else 2
    pvd = open(os.path.join(d, "mix_%g.pvd" % speed)).read()
    frames = re.findall(r'timestep="([^"]+)" part="0" file="([^"]+)"', pvd)
    res = []
    om = 2 * math.pi * speed
    for t, f in frames:
        sp, vv = read_vtu(os.path.join(d, f))
        res.append(census(sp, om * float(t), rout, stations, vv, om))
    n = len(res)
    print("grist-wedge frames=%d wedged_mean=%.3f trough_ov_max_mean=%.4f trough_ov_max=%.4f blade_ov_wedged_max_mean=%.4f "
          "blade_ov_wedged_max=%.4f trough_contacts_mean=%.1f" % (
              n, sum(x[0] for x in res) / n, sum(x[1] for x in res) / n, max(x[1] for x in res),
              sum(x[2] for x in res) / n, max(x[2] for x in res), sum(x[3] for x in res) / n))
    print(slip_line("grist-slip", om * 0.118))
    print(tn_line("grist-normal-torque"))


def tn_line(tag):
    n = max(len(TN), 1)
    return "%s censuses=%d mean_nm=%.3f mean_neg_part=%.3f mean_pos_part=%.3f" % (
        tag, len(TN), sum(TN) / n, sum(t for t in TN if t < 0) / n, sum(t for t in TN if t > 0) / n)


def slip_line(tag, vtip):
    """Slip speeds of wedged grains at the trough and at the blade, as fractions of the blade tip speed."""
    if not SLIP:
        return tag + " none"
    st = sorted(a for a, b in SLIP)
    sb = sorted(b for a, b in SLIP)
    n = len(SLIP)
    return ("%s wedged_samples=%d trough_slip_median=%.3f trough_slip_mean=%.3f frac_trough_slip>0.1=%.3f "
            "blade_slip_median=%.3f blade_slip_mean=%.3f (fractions of the tip speed %.3f m/s)" % (
                tag, n, st[n // 2] / vtip, sum(st) / n / vtip, sum(1 for a in st if a > 0.1 * vtip) / n,
                sb[n // 2] / vtip, sum(sb) / n / vtip, vtip))


if __name__ == "__main__":
    main()
