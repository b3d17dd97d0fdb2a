# Yade 2023.02a reference r7: leapfrog free fall, undamped and with Cundall damping 0.2.
# Run: yade -n -x r7_free_fall.py | grep -E '=|^#' > r7_free_fall.out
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
print('# r7 part 1: one dynamic particle sphere at the origin from rest, gravity (0,0,-9.81), damping 0, dt=1e-3.')
print('# z, vz after each O.step() (vz is the half-step velocity v^{n+1/2}; expected z_n = -g dt^2 n(n+1)/2).')
pm, wm, ip2 = setup(gravity=(0, 0, -9.81))
O.dt = 1e-3
S = O.bodies.append(utils.sphere((0, 0, 0), r, material=pm))
for n in range(1, 11):
    O.step()
    P('r7.a.step%d.z' % O.iter, O.bodies[S].state.pos[2])
    P('r7.a.step%d.vz' % O.iter, O.bodies[S].state.vel[2])
print('# r7 part 2: same sphere setup, NewtonIntegrator(damping=0.2), gravity (0,0,-10), dt=1e-3, 5 steps from rest.')
pm, wm, ip2 = setup(gravity=(0, 0, -10), damping=0.2)
O.dt = 1e-3
S = O.bodies.append(utils.sphere((0, 0, 0), r, material=pm))
for n in range(1, 6):
    O.step()
    P('r7.b.step%d.vz' % O.iter, O.bodies[S].state.vel[2])
    P('r7.b.step%d.z' % O.iter, O.bodies[S].state.pos[2])
