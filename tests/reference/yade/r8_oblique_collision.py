# Yade 2023.02a reference r8: oblique binary collision of two free spheres (friction, no bond).
# Run: yade -n -x r8_oblique_collision.py | grep -E '=|^#' > r8_oblique_collision.out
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
O.dt = 1e-6
A = O.bodies.append(utils.sphere((0, 0, 0), r, material=pm))
B = O.bodies.append(utils.sphere((0.0105, 0.004, 0), r, material=pm))
O.bodies[A].state.vel = (0.1, 0, 0)
print('# r8: oblique collision, no gravity, dt=1e-6, no cohesion flags. A dynamic at 0 with vel (0.1,0,0),')
print('# B dynamic at (0.0105,0.004,0) at rest. first_contact_iter = first O.iter after which the A-B interaction is real;')
print('# separation_iter = first O.iter after which it is no longer real; then 100 more steps.')
first = None; sep = None; maxUn = 0.0; maxFn = 0.0; maxFs = 0.0
while O.iter < 100000:
    O.step()
    I = real(A, B)
    if I is not None:
        if first is None:
            first = O.iter
            P('r8.first_contact.iter', O.iter); P('r8.first_contact.un', I.geom.penetrationDepth)
            PV('r8.first_contact.normal', I.geom.normal)
            P('r8.kn', I.phys.kn); P('r8.ks', I.phys.ks); P('r8.cohesionBroken', int(I.phys.cohesionBroken))
        maxUn = max(maxUn, I.geom.penetrationDepth); maxFn = max(maxFn, fn(I)); maxFs = max(maxFs, I.phys.shearForce.norm())
    elif first is not None and sep is None:
        sep = O.iter
        P('r8.separation.iter', O.iter)
        O.run(100, True)
        break
P('r8.max_un', maxUn); P('r8.max_fn', maxFn); P('r8.max_fs', maxFs)
P('r8.end.iter', O.iter)
for nm, b in (('A', A), ('B', B)):
    st = O.bodies[b].state
    PV('r8.end.%s.pos' % nm, st.pos); PV('r8.end.%s.vel' % nm, st.vel); PV('r8.end.%s.angVel' % nm, st.angVel)
mA = O.bodies[A].state.mass; mB = O.bodies[B].state.mass
PV('r8.end.momentum', mA * O.bodies[A].state.vel + mB * O.bodies[B].state.vel)
P('r8.end.kinetic_energy_translational', 0.5 * mA * O.bodies[A].state.vel.squaredNorm() + 0.5 * mB * O.bodies[B].state.vel.squaredNorm())
P('r8.initial.kinetic_energy', 0.5 * mA * 0.1**2)
