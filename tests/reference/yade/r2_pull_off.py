# Yade 2023.02a reference r2: bonded pair (normal cohesion), kinematic pull-off at 1e-4 m/s.
# Run: yade -n -x r2_pull_off.py | grep -E '=|^#' > r2_pull_off.out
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
pm, wm, ip2 = setup()
O.dt = 1e-5
A = O.bodies.append(utils.sphere((0, 0, 0), r, material=pm, fixed=True))
B = O.bodies.append(utils.sphere((0.01 - 1e-6, 0, 0), r, material=pm, fixed=True))
ip2.setCohesionNow = True
ip2.setCohesionOnNewContacts = True
print('# r2: A fixed at 0, B fixed at (0.01-1e-6,0,0), dt=1e-5, setCohesionNow=setCohesionOnNewContacts=True.')
print('# After step 1 (bond formed) B.vel=(1e-4,0,0) until the interaction is no longer real.')
O.step()
I = real(A, B)
P('r2.step1.un', I.geom.penetrationDepth)
P('r2.step1.fn', fn(I))
P('r2.step1.kn', I.phys.kn)
P('r2.step1.ks', I.phys.ks)
P('r2.step1.normalAdhesion', I.phys.normalAdhesion)
P('r2.step1.shearAdhesion', I.phys.shearAdhesion)
P('r2.step1.cohesionBroken', int(I.phys.cohesionBroken))
P('r2.step1.fragile', int(I.phys.fragile))
P('r2.step1.tanphi', I.phys.tangensOfFrictionAngle)
O.bodies[B].state.vel = (1e-4, 0, 0)
lastUn = lastFn = None; minFn = 1e300; lastIter = None
while O.iter < 100000:
    O.step()
    I = real(A, B)
    if I is None:
        break
    lastUn = I.geom.penetrationDepth; lastFn = fn(I); lastIter = O.iter
    minFn = min(minFn, lastFn)
P('r2.vanished_iter', O.iter)
P('r2.last_real_iter', lastIter)
P('r2.last_real.un', lastUn)
P('r2.last_real.fn', lastFn)
P('r2.min_fn', minFn)
P('r2.Bpos_at_vanish.x', O.bodies[B].state.pos[0])
