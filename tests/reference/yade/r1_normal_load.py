# Yade 2023.02a reference r1: two fixed CohFrictMat spheres, kinematic normal loading from exact touch.
# Run: yade -n -x r1_normal_load.py | grep -E '=|^#' > r1_normal_load.out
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
B = O.bodies.append(utils.sphere((0.01, 0, 0), r, material=pm, fixed=True))
O.bodies[B].state.vel = (-1e-3, 0, 0)
print('# r1: A fixed at 0, B fixed at (0.01,0,0) (exact touch), B.vel=(-1e-3,0,0), dt=1e-5, no cohesion flags.')
print('# Values after O.step() with O.iter=N: geometry/forces were computed in step N from positions BEFORE')
print('# that step\'s Newton move, i.e. after N-1 moves: un = (N-1)*1e-8. B.pos.x is after N moves.')
print('# forceB = O.forces.f(B) (force on body 2, +x = repulsion).')
P('r1.dt', O.dt)
for n in range(1, 101):
    O.step()
    if n == 1 or n % 10 == 0:
        I = real(A, B)
        k = 'r1.step%d' % O.iter
        P(k + '.Bpos.x', O.bodies[B].state.pos[0])
        if I is None:
            P(k + '.real', 0); continue
        P(k + '.real', 1)
        P(k + '.un', I.geom.penetrationDepth)
        P(k + '.fn', fn(I))
        P(k + '.kn', I.phys.kn)
        P(k + '.ks', I.phys.ks)
        P(k + '.fs', I.phys.shearForce.norm())
        P(k + '.cohesionBroken', int(I.phys.cohesionBroken))
        PV(k + '.forceB', O.forces.f(B))
