# Yade 2023.02a mixing power of the two-station slice (scenes/drum_slice.ron), with diagnostics.
# Same materials, engines, dt and torque measurement as tests/reference/yade/drum_power.py; facets and cloud from
# gen_slice.py. One process deposits (unless the bed exists) and then mixes at SPEED.
#
#   python3 tests/reference/yade/slice/gen_slice.py /tmp/h2/base
#   REF_DIR=/tmp/h2/base SPEED=0.95 nice -n 5 yade -j1 -n -x tests/reference/yade/slice/slice_power.py
#
# Environment: REF_DIR (trough.stl, agitator.stl, cloud.txt; beds are cached there as bed_raw.yade.gz / bed_coh.yade.gz),
#   SPEED (rev/s, 0.95), COHESION (1: setCohesionNow + setCohesionOnNewContacts after deposition; 0: none),
#   SPINUP_REVS (0.5), MEASURE_REVS (3), DIAG_EVERY (steps between contact censuses, 100), MODE (all | deposit).
# Deposition: damping 0.2, agitator at rest, until unbalancedForce < 1e-3 (checked every 200 steps) or 6 s.
# Torque: utils.sumTorques(agitator ids, +x, origin) after the InteractionLoop, every step; power = -T * omega.
# Census (every DIAG_EVERY steps, from the interactions): wedged grains (blade and trough overlaps both > 1 % r, as
#   grist's WEDGE_OVERLAP_RATIO), the largest blade overlap / r, grains with >= 2 real contacts on trough facets and on
#   agitator facets (facet multi-contacts), the share of the shaft torque carried by wedged grains; and, from the
#   positions only, wedge_metrics.census (the same code run on grist's VTK frames): wedged grains and overlaps against
#   the ANALYTIC cylinder and plates, slip speeds of wedged grains, and the shaft torque of the blade contacts' normal
#   forces (kn * overlap along the geometric normal), split into its negative and positive parts.
#   BLADE_ROUT (0.118) must match gen_slice.py --blade-rout for that census. DEDUP: see below.
import math
import os
import sys
import time

from yade import ymport, utils

# under `yade -x`, __file__ is yade's own launcher: look next to the script as given on the command line, and in the repo
for _d in [os.path.dirname(os.path.abspath(a)) for a in sys.argv if a.endswith("slice_power.py")] + \
        [os.path.join(os.getcwd(), "tests", "reference", "yade", "slice")]:
    sys.path.insert(0, _d)
    sys.path.insert(0, os.path.join(_d, "..", "..", "..", "..", "benches", "reference"))
import yade_scene  # noqa: E402  (materials, facets, spheres, engines: the same scene as drum_power.py)
import wedge_metrics  # noqa: E402  (analytic-geometry census, the same code as for grist's VTK frames)

REF = os.environ.get("REF_DIR", os.getcwd())
MODE = os.environ.get("MODE", "all")
SPEED = float(os.environ.get("SPEED", "0.95"))
COH = os.environ.get("COHESION", "1") == "1"
SPINUP_REVS = float(os.environ.get("SPINUP_REVS", "0.5"))
MEASURE_REVS = float(os.environ.get("MEASURE_REVS", "3"))
DIAG_EVERY = int(os.environ.get("DIAG_EVERY", "100"))
# DEDUP=1: after each InteractionLoop, for every grain with several real contacts on the trough's U surface
# (half-cylinder polygon + side walls: facets whose normal has no x part), keep only the deepest and remove the others'
# force and torque from the grain (O.forces.addF/addT), i.e. one contact per grain on the U as with grist's analytic
# trough. The trough is static, so its own forces do not matter. The power is read after this correction.
# DEDUP=2: the same, and also per agitator part (the shaft prism; each arm and each blade quad = 2 triangles): the removed
# contacts' forces are also taken off the agitator facets (their reaction, at the contact point), so the torque is corrected.
DEDUP = int(os.environ.get("DEDUP", "0"))
DT = 3.58e-5
AXIS = Vector3(1, 0, 0)
ORIGIN = Vector3(0, 0, 0)
RAW = os.path.join(REF, "bed_raw.yade.gz")
BONDED = os.path.join(REF, "bed_coh.yade.gz")


def say(s):
    print(s)
    sys.stdout.flush()


def build():
    """The shared scene (benches/reference/yade_scene.py); TROUGH_FRICTION_DEG: a steel of its own for the trough
    with that friction angle (default: the same steel, 40.1 deg); use a fresh REF_DIR (the bed is deposited with it)."""
    tf = os.environ.get("TROUGH_FRICTION_DEG")
    yade_scene.build(REF, DT, None if tf is None else float(tf))


eng, ip2f, bonds = yade_scene.engine, yade_scene.ip2_functor, yade_scene.bonds


def deposit():
    build()
    t0 = time.time()
    n = 0
    unb = 1.0
    while n < int(round(6.0 / DT)):
        O.run(200, True)
        n += 200
        unb = utils.unbalancedForce()
        if unb < 1e-3:
            break
    sph = [b for b in O.bodies if isinstance(b.shape, Sphere)]
    col = 0.011
    tops = {}
    for b in sph:
        k = (math.floor(b.state.pos[0] / col), math.floor(b.state.pos[1] / col))
        tops[k] = max(tops.get(k, -1e9), b.state.pos[2] + b.shape.radius)
    t = sorted(tops.values())
    say("slice-deposit t_s=%.4f steps=%d unbalanced=%.3e wall_s=%.0f fill_height_median_mm=%.2f"
        % (O.time, n, unb, time.time() - t0, (t[len(t) // 2] + 0.125) * 1e3))
    O.save(RAW)
    ip2 = ip2f()
    ip2.setCohesionNow = True
    ip2.setCohesionOnNewContacts = True
    O.run(1, True)
    k = 0
    while ip2.setCohesionNow and k < 5:
        O.run(1, True)
        k += 1
    say("slice-bonds bonds_at_activation=%d" % bonds())
    O.save(BONDED)


class Rec:
    def __init__(self, ag, omega):
        self.ag = list(ag)
        self.agset = set(ag)
        self.omega = omega
        self.on = False
        self.trace = []
        self.k = 0
        self.acens = []  # wedge_metrics.census on the analytic geometry
        self.rout = float(os.environ.get("BLADE_ROUT", "0.118"))
        self.t0 = O.time
        self.cens = []  # (wedged, max_blade_ov_over_r, multi_trough, multi_agit, wedged_torque_share, n_blade_contacts)

    def step(self):
        if not self.on:
            return
        self.trace.append(utils.sumTorques(self.ag, AXIS, ORIGIN))
        self.k += 1
        if self.k % DIAG_EVERY == 0:
            self.census()

    def census(self):
        bs = [b for b in O.bodies if isinstance(b.shape, Sphere)]
        sp = [((b.state.pos[0], b.state.pos[1], b.state.pos[2]), b.shape.radius) for b in bs]
        vv = [(tuple(b.state.vel), tuple(b.state.angVel)) for b in bs]
        self.acens.append(wedge_metrics.census(sp, self.omega * (O.time - self.t0), self.rout, 2, vv, self.omega))
        blade = {}
        trough = {}
        ntr = {}
        nag = {}
        tq = {}
        for i in O.interactions:
            if not i.isReal or not isinstance(O.bodies[i.id1].shape, Facet):
                continue
            s = i.id2
            r = O.bodies[s].shape.radius
            ov = i.geom.penetrationDepth / r
            if ov <= 0:
                continue
            if i.id1 in self.agset:
                blade[s] = max(blade.get(s, 0.0), ov)
                nag[s] = nag.get(s, 0) + 1
                f = -(i.phys.normalForce + i.phys.shearForce)
                tq[s] = tq.get(s, 0.0) + AXIS.dot(i.geom.contactPoint.cross(f))
            else:
                trough[s] = max(trough.get(s, 0.0), ov)
                ntr[s] = ntr.get(s, 0) + 1
        w = [s for s in blade if blade[s] > 0.01 and trough.get(s, 0.0) > 0.01]
        ttot = sum(tq.values())
        tw = sum(tq[s] for s in w)
        self.cens.append((len(w), max(blade.values(), default=0.0), sum(1 for s in ntr if ntr[s] >= 2),
                          sum(1 for s in nag if nag[s] >= 2), tw, ttot, len(blade)))


class Dedup:
    def __init__(self):
        ag = list(eng(RotationEngine).ids)
        agset = set(ag)
        u = [b.id for b in O.bodies if isinstance(b.shape, Facet) and b.id not in agset and abs(b.shape.normal[0]) < 1e-6]
        self.groups = [u]
        if DEDUP >= 2:
            nshaft = 16 * 2 * int(os.environ.get("NX", "2"))  # gen_stl: shaft first (16 sides x NX pieces x 2 triangles)
            self.groups.append(ag[:nshaft])
            self.groups += [ag[k:k + 2] for k in range(nshaft, len(ag), 2)]  # then arm quad, blade quad, ...
        self.agset = agset
        self.removed = 0
        self.steps = 0

    def step(self):
        for g in self.groups:
            self.group(g)
        self.steps += 1

    def group(self, facets):
        best = {}
        extra = {}
        for f in facets:
            for i in O.interactions.withBody(f):
                if not i.isReal:
                    continue
                s = i.id2
                d = i.geom.penetrationDepth
                if s in best:
                    if d > best[s][0]:
                        extra.setdefault(s, []).append(best[s][1])
                        best[s] = (d, i)
                    else:
                        extra.setdefault(s, []).append(i)
                else:
                    best[s] = (d, i)
        for s, lst in extra.items():
            x = O.bodies[s].state.pos
            for i in lst:
                F = i.phys.normalForce + i.phys.shearForce  # force on the grain (id2)
                O.forces.addF(s, -F)
                O.forces.addT(s, -(i.geom.contactPoint - x).cross(F))
                if i.id1 in self.agset:  # undo the reaction on the agitator facet too
                    O.forces.addF(i.id1, F)
                    O.forces.addT(i.id1, (i.geom.contactPoint - O.bodies[i.id1].state.pos).cross(F))
                self.removed += 1


def mix():
    O.load(BONDED if COH else RAW)
    newton = eng(NewtonIntegrator)
    rot = eng(RotationEngine)
    ip2 = ip2f()
    if not COH:
        ip2.setCohesionNow = False
        ip2.setCohesionOnNewContacts = False
    omega = 2 * math.pi * SPEED
    newton.damping = 0.0
    rot.angularVelocity = omega
    b0 = bonds()
    rec = Rec(rot.ids, omega)  # t0 = O.time at the start of mixing: the agitator angle is 0 there
    global slice_rec
    slice_rec = rec
    at = O.engines.index(eng(InteractionLoop))
    extra = []
    if DEDUP:
        global slice_dedup
        slice_dedup = Dedup()
        extra = [PyRunner(command="slice_dedup.step()", iterPeriod=1)]
    O.engines = O.engines[:at + 1] + extra + [PyRunner(command="slice_rec.step()", iterPeriod=1)] + O.engines[at + 1:]
    t0 = time.time()
    O.run(int(round(SPINUP_REVS / SPEED / DT)), True)
    rec.on = True
    O.run(int(round(MEASURE_REVS / SPEED / DT)), True)
    tr = rec.trace
    torque = sum(tr) / len(tr)
    rs = int(round(1.0 / SPEED / DT))
    revs = [-sum(tr[k:k + rs]) / rs * omega for k in range(0, len(tr) - rs + 1, rs)]
    c = rec.cens
    nc = max(len(c), 1)
    with open(os.path.join(REF, "torque_%g_coh%d_dedup%d.txt" % (SPEED, int(COH), int(DEDUP))), "w") as f:
        f.write("\n".join("%.6e" % t for t in tr) + "\n")
    say("slice-yade speed=%g cohesion=%d dedup=%d power_w=%.4f torque_nm=%.5f rev_means_w=%s torque_min=%.2f torque_max=%.2f "
        "bonds_start=%d bonds_end=%d wall_s=%.0f"
        % (SPEED, int(COH), int(DEDUP), -torque * omega, torque, ",".join("%.2f" % x for x in revs), min(tr), max(tr), b0, bonds(),
           time.time() - t0))
    a = rec.acens
    na = max(len(a), 1)
    say("slice-wedge analytic: wedged_mean=%.3f trough_ov_max_mean=%.4f trough_ov_max=%.4f blade_ov_wedged_max_mean=%.4f "
        "blade_ov_wedged_max=%.4f trough_contacts_mean=%.1f" % (sum(x[0] for x in a) / na, sum(x[1] for x in a) / na,
        max(x[1] for x in a), sum(x[2] for x in a) / na, max(x[2] for x in a), sum(x[3] for x in a) / na))
    say(wedge_metrics.slip_line("slice-slip", omega * 0.118))
    say(wedge_metrics.tn_line("slice-normal-torque"))
    if DEDUP:
        say("slice-dedup removed_contact_steps=%d steps=%d per_step=%.2f"
            % (slice_dedup.removed, slice_dedup.steps, slice_dedup.removed / max(slice_dedup.steps, 1)))
    say("slice-diag speed=%g censuses=%d wedged_mean=%.3f wedged_step_fraction=%.3f max_blade_ov_r=%.3f "
        "mean_max_blade_ov_r=%.4f multi_trough_mean=%.2f multi_agitator_mean=%.2f wedged_torque_share=%.3f "
        "blade_contacts_mean=%.2f"
        % (SPEED, len(c), sum(x[0] for x in c) / nc, sum(1 for x in c if x[0] > 0) / nc, max(x[1] for x in c),
           sum(x[1] for x in c) / nc, sum(x[2] for x in c) / nc, sum(x[3] for x in c) / nc,
           sum(x[4] for x in c) / (sum(x[5] for x in c) or 1.0), sum(x[6] for x in c) / nc))


if not os.path.exists(BONDED):
    deposit()
if MODE == "all":
    mix()
