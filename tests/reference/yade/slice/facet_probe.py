# Static probe of Yade's facet multi-contacts (no dynamics): fixed spheres r = 5 mm pressed by a set overlap delta into
#   (a) the 64-segment trough polygon of gen_slice.py (overlap measured from the true cylinder R = 0.125 m), and
#   (b) a blade's tip edge (sphere centre beyond the tip, in the blade plane, at the edge),
# at many positions; one step each round, then the radial (resp. edge-normal) force summed over all facet contacts of a
# sphere, divided by kn * delta of a single contact. Ratio 1 = one analytic contact (grist); >1 = facet artefact.
#   REF_DIR=/tmp/h2/base nice -n 5 yade -j1 -n -x tests/reference/yade/slice/facet_probe.py
import math, os, random
from yade import ymport, utils
REF = os.environ.get("REF_DIR", os.getcwd())
R, r = 0.125, 0.005
grain = O.materials.append(CohFrictMat(young=20e6, poisson=0.3, density=2092.0, frictionAngle=0.7, isCohesive=False))
steel = O.materials.append(CohFrictMat(young=200e9, poisson=0.3, density=7750.0, frictionAngle=0.7, isCohesive=False))
tr = O.bodies.append(ymport.stl(os.path.join(REF, "trough.stl"), material=steel))
ag = O.bodies.append(ymport.stl(os.path.join(REF, "agitator.stl"), material=steel))
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], label="collider"),
             InteractionLoop([Ig2_Facet_Sphere_ScGeom6D()], [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys()],
                             [Law2_ScGeom6D_CohFrictPhys_CohesionMoment()]),
             NewtonIntegrator(damping=0, gravity=(0, 0, 0))]
O.dt = 1e-9
L = max(max(O.bodies[i].shape.vertices[k][0] + O.bodies[i].state.pos[0] for k in range(3)) for i in tr)
rng = random.Random(1)
# grid of probe spheres: x spacing 12 mm, angle spacing 12 mm / 0.12 m; only the lower half-cylinder, away from ends
xs = [0.012 + 0.012 * k for k in range(int((L - 0.024) / 0.012))]
angs = [-math.pi / 2 + 0.1 * k for k in range(-12, 13)]
sph = [O.bodies.append(utils.sphere((0, 0, 0), r, material=grain, fixed=True)) for _ in range(len(xs) * len(angs))]


def trough_round(delta):
    O.interactions.clear()
    collider.doSort = True  # spheres were teleported and interactions cleared: force a full re-detection
    dx, da = rng.uniform(0, 0.012), rng.uniform(0, 0.1)
    k = 0
    for x in xs:
        for a in angs:
            rho = R - r + delta
            O.bodies[sph[k]].state.pos = (x + dx, rho * math.cos(a + da), rho * math.sin(a + da))
            k += 1
    O.step()
    out = []
    for s in sph:
        p = O.bodies[s].state.pos
        er = Vector3(0, p[1], p[2]).normalized()
        f = 0.0; n = 0; kn = None
        for i in O.interactions.withBody(s):
            if i.isReal and i.geom.penetrationDepth > 0:
                f += -(i.phys.normalForce).dot(er)  # force on the sphere pushes it inward (-e_r)
                n += 1; kn = i.phys.kn
        if kn:
            out.append((f / (kn * delta), n))
    return out


for dr in (0.02, 0.1, 0.2, 0.3):
    res = []
    for _ in range(8):
        res += trough_round(dr * r)
    rat = sorted(x[0] for x in res)
    print("probe-trough delta_over_r=%.2f samples=%d ratio_mean=%.3f ratio_median=%.3f ratio_p90=%.3f ratio_max=%.3f "
          "contacts_mean=%.2f frac_multi=%.2f" % (dr, len(res), sum(rat) / len(rat), rat[len(rat) // 2],
          rat[int(0.9 * len(rat))], rat[-1], sum(x[1] for x in res) / len(res), sum(1 for x in res if x[1] > 1) / len(res)))

# (b) blade tip edge: blade 0 of station 0 at phi = 45 deg; the tip edge is the segment at radius 0.118 along u.
phi = math.radians(45.0); t = math.radians(10.0)
er = Vector3(0, math.cos(phi), math.sin(phi)); et = Vector3(0, -math.sin(phi), math.cos(phi))
u = Vector3(math.cos(t), 0, 0) + et * math.sin(t)
x0 = Vector3(0.5 * L / 2, 0, 0)
ROUT = float(os.environ.get("BLADE_ROUT", "0.118"))
nrm = u.cross(er).normalized()
for dr in (0.02, 0.1, 0.3):
    res = []
    for k in range(60):
        O.interactions.clear()
        collider.doSort = True  # spheres were teleported and interactions cleared: force a full re-detection
        for s in sph:
            O.bodies[s].state.pos = (5, 5, 5)  # park
        w = -0.024 + 0.048 * k / 59.0           # along the edge (half width 25 mm)
        beta = math.radians(rng.uniform(-80, 80))  # direction in the plane normal to the edge: outward ... sideways
        d = er * math.cos(beta) + nrm * math.sin(beta)
        c = x0 + er * ROUT + u * w + d * (r - dr * r)
        O.bodies[sph[0]].state.pos = c
        O.step()
        f = 0.0; n = 0; kn = None
        for i in O.interactions.withBody(sph[0]):
            if i.isReal and i.geom.penetrationDepth > 0:
                f += i.phys.normalForce.dot(d) if i.id2 == sph[0] else -i.phys.normalForce.dot(d)
                n += 1; kn = i.phys.kn
        if kn:
            res.append((abs(f) / (kn * dr * r), n))
    rat = sorted(x[0] for x in res)
    print("probe-blade-tip delta_over_r=%.2f samples=%d ratio_mean=%.3f ratio_max=%.3f contacts_mean=%.2f frac_multi=%.2f"
          % (dr, len(res), sum(rat) / len(rat), rat[-1], sum(x[1] for x in res) / len(res),
             sum(1 for x in res if x[1] > 1) / len(res)))
