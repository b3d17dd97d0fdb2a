# Yade 2023.02a reference r6: sphere hit by a flat 2-facet plate rotated by RotationEngine; plate torque.
# Run: yade -n -x r6_plate_drag.py | grep -E '=|^#' > r6_plate_drag.out
# ---- common setup (identical in every r*.py) ----
from yade import *
from math import radians, pi, sqrt
import os
# ENGINE_FIRST=1: RotationEngine before the InteractionLoop (grist's order: kinematics, then contacts) -> r6b keys.
ENGINE_FIRST = os.environ.get('ENGINE_FIRST') == '1'
PFX = 'r6b' if ENGINE_FIRST else 'r6'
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
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()])] + (list(kinematic) if ENGINE_FIRST else []) + [
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Facet_Sphere_ScGeom6D()],
            [ip2, Ip2_FrictMat_FrictMat_FrictPhys()],
            [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(), Law2_ScGeom_FrictPhys_CundallStrack()])]
        + ([] if ENGINE_FIRST else list(kinematic)) + [NewtonIntegrator(damping=damping, gravity=gravity)])
    return pm, wm, ip2
r = 0.005
# ---- scenario ----
rot = RotationEngine(ids=[], rotationAxis=(1, 0, 0), angularVelocity=3.0, rotateAroundZero=True, zeroPoint=(0, 0, 0), label='rot')
pm, wm, ip2 = setup(kinematic=[rot])
O.dt = 1e-5
F1 = O.bodies.append(utils.facet([(-0.025, 0, 0.05), (0.025, 0, 0.05), (0.025, 0, 0.10)], material=wm))
F2 = O.bodies.append(utils.facet([(-0.025, 0, 0.05), (0.025, 0, 0.10), (-0.025, 0, 0.10)], material=wm))
rot.ids = [F1, F2]
plate = [F1, F2]
SPOS = (0.012, -0.004999, 0.062)
S = O.bodies.append(utils.sphere(SPOS, r, material=pm))
axis = Vector3(1, 0, 0); a0 = Vector3(0, 0, 0)
print('# ' + PFX + ': plate of two steel facets (fixed) in y=0, x in [-0.025,0.025], z in [0.05,0.10], driven by')
print('# RotationEngine(axis +x, 3 rad/s, rotateAroundZero, zeroPoint 0) placed ' + ('BEFORE InteractionLoop (so step 1 already sees the plate velocity)' if ENGINE_FIRST else 'after InteractionLoop') + '. No gravity, dt=1e-5.')
print('# Dynamic particle sphere at (0.012,-0.004999,0.062) (overlap 1e-6 with the face; in-plane point lies in facet 0')
print('# (lower-right triangle), 17.7 mm from the diagonal, so only facet 0 can touch).')
print('# torque_x = sum over real facet interactions of axis.((contactPoint-0) x -(normalForce+shearForce)) (torque on plate)')
print('# plateF = sum of -(normalForce+shearForce) over real facet interactions; plateF_forces = O.forces.f(F1)+O.forces.f(F2)')
print('# sumTorques = utils.sumTorques(plate, axis, 0) (uses O.forces; correct here since wall contacts are CohFrictPhys).')
print('# Values are after O.step() with O.iter=N. Dense output every step for N=1..60 (the contact lasts N=1..23), then every 100.')
P(PFX + '.facet0.id', F1); P(PFX + '.facet1.id', F2); P(PFX + '.sphere.id', S)
PV(PFX + '.facet0.pos0', O.bodies[F1].state.pos); PV(PFX + '.facet1.pos0', O.bodies[F2].state.pos)
def sample(k):
    st = O.bodies[S].state
    PV(k + '.pos', st.pos); PV(k + '.vel', st.vel); PV(k + '.angVel', st.angVel)
    T = 0.0; Fp = Vector3(0, 0, 0); nreal = 0; nfac = [0, 0]
    for I in O.interactions:
        if not I.isReal: continue
        nreal += 1
        if I.id1 in plate:
            f = -(I.phys.normalForce + I.phys.shearForce)
            T += axis.dot((I.geom.contactPoint - a0).cross(f)); Fp += f
            nfac[plate.index(I.id1)] += 1
    P(k + '.nreal', nreal); P(k + '.nreal_facet0', nfac[0]); P(k + '.nreal_facet1', nfac[1])
    P(k + '.torque_x', T); PV(k + '.plateF', Fp)
    PV(k + '.plateF_forces', O.forces.f(F1) + O.forces.f(F2))
    P(k + '.sumTorques', utils.sumTorques(plate, axis, a0))
    I = real(F1, S)
    if I is not None:
        P(k + '.c0.un', I.geom.penetrationDepth); P(k + '.c0.fn', fn(I)); P(k + '.c0.fs.norm', I.phys.shearForce.norm())
        PV(k + '.c0.contactPoint', I.geom.contactPoint); PV(k + '.c0.normal', I.geom.normal)
    return T, nreal, nfac
maxT = 0.0; maxTiter = 0; firstIter = None; lastIter = None; both = 0
for n in range(1, 3001):
    O.step()
    dense = n <= 60
    if dense or n % 100 == 0:
        T, nreal, nfac = sample(PFX + '.step%d' % O.iter)
    else:
        T = 0.0; nfac = [0, 0]
        for I in O.interactions:
            if I.isReal and I.id1 in plate:
                T += axis.dot((I.geom.contactPoint - a0).cross(-(I.phys.normalForce + I.phys.shearForce))); nfac[plate.index(I.id1)] += 1
    if sum(nfac) > 0:
        if firstIter is None: firstIter = O.iter
        lastIter = O.iter
    if nfac[0] > 0 and nfac[1] > 0: both += 1
    if abs(T) > abs(maxT): maxT = T; maxTiter = O.iter
P(PFX + '.contact.first_iter', firstIter); P(PFX + '.contact.last_iter', lastIter)
P(PFX + '.contact.steps_with_both_facets', both)
P(PFX + '.max_abs_torque_x.value', maxT); P(PFX + '.max_abs_torque_x.iter', maxTiter)
PV(PFX + '.final.facet0.pos', O.bodies[F1].state.pos)
