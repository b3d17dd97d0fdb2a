# Yade 2023.02a reference r5: dynamic sphere dropped from exact touch onto a steel facet under gravity.
# Run: yade -n -x r5_sphere_on_wall.py | grep -E '=|^#' > r5_sphere_on_wall.out
# ---- common setup (identical in every r*.py) ----
from yade import *
from math import radians, pi, sqrt
def P(k, v): print('%s=%.17g' % (k, v))
def PV(k, v):
    for c, x in zip('xyz', v): P(k + '.' + c, x)
def real(a, b):
    try: I = O.interactions[a, b]
    except Exception: return None
    return I if I.isReal else None
def fn(I): return I.phys.normalForce.dot(I.geom.normal)

def setup(gravity=(0, 0, 0), damping=0, kinematic=[]):
    """Common setup; returns (particle material id, wall material id, ip2 functor)."""
    O.reset()
    pm = O.materials.append(CohFrictMat(young=20e6, poisson=0.3, density=2092, frictionAngle=radians(40.3),
        normalCohesion=61e3, shearCohesion=61e3, isCohesive=True, fragile=True, momentRotationLaw=False))
    wm = O.materials.append(CohFrictMat(young=200e9, poisson=0.3, density=7750, frictionAngle=radians(40.1),
        isCohesive=False))
    ip2 = Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(label='ip2')
    O.engines = ([ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Facet_Sphere_ScGeom6D()],
            [ip2, Ip2_FrictMat_FrictMat_FrictPhys()],
            [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(), Law2_ScGeom_FrictPhys_CundallStrack()])]
        + list(kinematic) + [NewtonIntegrator(damping=damping, gravity=gravity)])
    return pm, wm, ip2
r = 0.005
# ---- scenario ----
pm, wm, ip2 = setup(gravity=(0, 0, -9.81))
O.dt = 1e-5
F = O.bodies.append(utils.facet([(-0.05, -0.05, 0), (0.05, -0.05, 0), (0, 0.06, 0)], material=wm))
S = O.bodies.append(utils.sphere((0, 0, 0.005), r, material=pm))
print('# r5: steel facet (CohFrictMat isCohesive=False, fixed) in z=0, dynamic particle sphere at (0,0,0.005)')
print('# (exact touch), gravity (0,0,-9.81), dt=1e-5, damping 0, no cohesion flags. Facet is id1, sphere id2.')
print('# Facet-sphere contacts are created only when un>0, so the sphere first falls freely.')
print('# stepN.* = after O.step() with O.iter=N; z,vz = sphere state after the step (vz is the half-step velocity);')
print('# un,fn,kn,ks = interaction values computed in step N (0 and real=0 if there is no real interaction).')
st = O.bodies[S].state
P('r5.mass', st.mass)
PV('r5.facet.pos', O.bodies[F].state.pos)
first = None; kn = None; maxUn = 0.0; nLost = 0; wasReal = False
for n in range(1, 3001):
    O.step()
    I = real(F, S)
    if I is not None:
        if first is None:
            first = O.iter
            P('r5.first_contact.iter', O.iter); P('r5.first_contact.un', I.geom.penetrationDepth)
            P('r5.first_contact.fn', fn(I)); P('r5.first_contact.z', st.pos[2]); P('r5.first_contact.vz', st.vel[2])
            PV('r5.first_contact.normal', I.geom.normal)
            P('r5.first_contact.refR1', I.geom.refR1); P('r5.first_contact.refR2', I.geom.refR2)
            P('r5.tanphi', I.phys.tangensOfFrictionAngle)
        kn = I.phys.kn; maxUn = max(maxUn, I.geom.penetrationDepth)
    if wasReal and I is None: nLost += 1
    wasReal = I is not None
    if n % 100 == 0:
        k = 'r5.step%d' % O.iter
        P(k + '.z', st.pos[2]); P(k + '.vz', st.vel[2])
        P(k + '.real', 0 if I is None else 1)
        P(k + '.un', 0 if I is None else I.geom.penetrationDepth)
        P(k + '.fn', 0 if I is None else fn(I))
        P(k + '.kn', 0 if I is None else I.phys.kn)
        P(k + '.ks', 0 if I is None else I.phys.ks)
P('r5.kn', kn)
P('r5.equilibrium_overlap_mg_over_kn', st.mass * 9.81 / kn)
P('r5.max_un', maxUn)
P('r5.contact_lost_count', nLost)
