# Yade 2023.02a reference r10: PWaveTimeStep, particle mass and inertia.
# Run: yade -n -x r10_pwave.py | grep -E '=|^#' > r10_pwave.out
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
print('# r10: PWaveTimeStep() = min over spheres of r/sqrt(E/rho) (facets ignored).')
print('# mass_formula = 4/3 pi r^3 rho; inertia_formula = 2/5 m r^2; PWaveTimeStep_formula = r/sqrt(E/rho).')
print('# all3 = three spheres r=0.0045, 0.005, 0.0055 in one scene (particle material); single.rX = one sphere alone.')
pm, wm, ip2 = setup()
for i, rr in enumerate((0.0045, 0.005, 0.0055)):
    O.bodies.append(utils.sphere((0.1 * i, 0, 0), rr, material=pm))
P('r10.all3.PWaveTimeStep', PWaveTimeStep())
P('r10.all3.0.7xPWaveTimeStep', 0.7 * PWaveTimeStep())
for rr in (0.0045, 0.005, 0.0055):
    pm, wm, ip2 = setup()
    b = O.bodies.append(utils.sphere((0, 0, 0), rr, material=pm))
    k = 'r10.single.r%g' % rr
    P(k + '.radius', rr)
    P(k + '.PWaveTimeStep', PWaveTimeStep())
    P(k + '.0.7xPWaveTimeStep', 0.7 * PWaveTimeStep())
    st = O.bodies[b].state
    P(k + '.mass', st.mass)
    PV(k + '.inertia', st.inertia)
pm, wm, ip2 = setup()
b = O.bodies.append(utils.sphere((0, 0, 0), 0.005, material=pm))
st = O.bodies[b].state
P('r10.r0.005.mass', st.mass)
P('r10.r0.005.inertia', st.inertia[0])
P('r10.r0.005.mass_formula', 4.0 / 3.0 * pi * 0.005**3 * 2092)
P('r10.r0.005.inertia_formula', 0.4 * st.mass * 0.005**2)
P('r10.r0.005.PWaveTimeStep_formula', 0.005 / sqrt(20e6 / 2092))
