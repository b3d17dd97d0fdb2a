# Yade 2023.02a reference r3: bonded pair at Fn=1 N, sheared by spinning B until the fragile bond breaks.
# Run: yade -n -x r3_shear_break.py | grep -E '=|^#' > r3_shear_break.out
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
def shear_until_break(pfx, verbose=True):
    """Scenario 3: Fn=1 N bonded contact sheared by spinning B about z until the bond breaks.
    Returns (A, B, ip2). Leaves the simulation at the step after the break."""
    pm, wm, ip2 = setup()
    O.dt = 1e-5
    A = O.bodies.append(utils.sphere((0, 0, 0), r, material=pm, fixed=True))
    B = O.bodies.append(utils.sphere((0.01 - 1e-5, 0, 0), r, material=pm, fixed=True))
    ip2.setCohesionNow = True
    ip2.setCohesionOnNewContacts = True
    O.step()
    I = real(A, B)
    if verbose:
        P(pfx + '.step1.un', I.geom.penetrationDepth)
        P(pfx + '.step1.fn', fn(I))
        P(pfx + '.step1.normalAdhesion', I.phys.normalAdhesion)
        P(pfx + '.step1.shearAdhesion', I.phys.shearAdhesion)
        P(pfx + '.step1.cohesionBroken', int(I.phys.cohesionBroken))
        P(pfx + '.step1.tanphi', I.phys.tangensOfFrictionAngle)
        P(pfx + '.expected_break_limit', I.phys.shearAdhesion + fn(I) * I.phys.tangensOfFrictionAngle)
    O.bodies[B].state.angVel = (0, 0, 0.2)
    prev = None
    def snap(I):
        return dict(iter=O.iter, fn=fn(I), fs=Vector3(I.phys.shearForce), un=I.geom.penetrationDepth,
                    broken=int(I.phys.cohesionBroken), nadh=I.phys.normalAdhesion, sadh=I.phys.shearAdhesion)
    def dump(k, s):
        P(k + '.iter', s['iter']); P(k + '.un', s['un']); P(k + '.fn', s['fn'])
        PV(k + '.fs', s['fs']); P(k + '.fs.norm', s['fs'].norm())
        P(k + '.cohesionBroken', s['broken']); P(k + '.normalAdhesion', s['nadh']); P(k + '.shearAdhesion', s['sadh'])
    while O.iter < 100000:
        O.step()
        I = real(A, B)
        cur = snap(I)
        if verbose and O.iter in (2, 100, 1000, 5000):
            P(pfx + '.iter%d.fs.norm' % O.iter, cur['fs'].norm())
            if O.iter == 2: PV(pfx + '.iter2.fs', cur['fs'])
        if cur['broken']:
            P(pfx + '.break_iter', O.iter)
            if verbose:
                dump(pfx + '.before_break', prev)
                dump(pfx + '.break', cur)
            O.step()
            I = real(A, B)
            if verbose: dump(pfx + '.after_break', snap(I))
            break
        prev = cur
    return A, B, ip2
print('# r3: A fixed at 0, B fixed at (0.01-1e-5,0,0) (Fn=1 N), dt=1e-5, setCohesionNow=setCohesionOnNewContacts=True.')
print('# Step 1 forms the bond; then B.angVel=(0,0,0.2) (tangential slip 1e-3 m/s), stepped until cohesionBroken.')
print('# before_break / break / after_break = values after the step before the break, the break step, the next step.')
print('# fs = phys.shearForce (shear part of the force on body 2 = B).')
shear_until_break('r3')
