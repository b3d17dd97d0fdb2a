# Yade 2023.02a reference r9: three spheres on a two-facet steel floor under gravity (many-contact dynamics).
# Run: yade -n -x r9_two_sphere_gravity_wall.py | grep -E '=|^#' > r9_two_sphere_gravity_wall.out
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
L = 0.1
def build(positions):
    pm, wm, ip2 = setup(gravity=(0, 0, -9.81))
    O.dt = 1e-5
    F1 = O.bodies.append(utils.facet([(-L, -L, 0), (L, -L, 0), (L, L, 0)], material=wm))
    F2 = O.bodies.append(utils.facet([(-L, -L, 0), (L, L, 0), (-L, L, 0)], material=wm))
    S = [O.bodies.append(utils.sphere(p, r, material=pm)) for p in positions]
    return [F1, F2], S
def contacts(k):
    n = 0
    for I in O.interactions:
        if not I.isReal: continue
        n += 1
        kk = '%s.I%d_%d' % (k, I.id1, I.id2)
        P(kk + '.un', I.geom.penetrationDepth); P(kk + '.fn', fn(I)); P(kk + '.fs.norm', I.phys.shearForce.norm())
    P(k + '.nreal', n)
def states(k, S):
    for j, b in enumerate(S):
        st = O.bodies[b].state
        PV('%s.s%d.pos' % (k, j), st.pos); PV('%s.s%d.vel' % (k, j), st.vel); PV('%s.s%d.angVel' % (k, j), st.angVel)
def run(pfx, S, nsteps, every):
    O.step()
    contacts(pfx + '.step1'); states(pfx + '.step1', S)
    ncount = {}
    for n in range(2, nsteps + 1):
        O.step()
        for I in O.interactions:
            if I.isReal: ncount[(I.id1, I.id2)] = ncount.get((I.id1, I.id2), 0) + 1
        if n % every == 0:
            states(pfx + '.step%d' % O.iter, S); contacts(pfx + '.step%d' % O.iter)
    for (a, b), c in sorted(ncount.items()):
        P(pfx + '.real_step_count.I%d_%d' % (a, b), c)

print('# r9 (as specified): steel facet floor z=0, two triangles covering x,y in [-0.1,0.1], facet 0 =')
print('# (-L,-L),(L,-L),(L,L), facet 1 = (-L,-L),(L,L),(-L,L) (shared diagonal y=x through the origin). Three dynamic')
print('# particle spheres at (0,0,0.0055), (0.0098,0,0.0055), (0.0049,0.0002,0.0140); gravity -9.81, dt=1e-5,')
print('# damping 0, no cohesion flags. Ids: facets 0,1; spheres s0=2, s1=3, s2=4. Key Ia_b = interaction id1=a,id2=b.')
print('# NOTE: initial sphere-sphere overlaps are 2e-4 m (s0-s1) and 1.867e-4 m (s0-s2, s1-s2) -> Fn ~ 20 N >> weight')
print('# (0.0107 N): the cluster explodes in the first ~25 steps, s0 sits on the floor diagonal and touches BOTH facets,')
print('# and after that all spheres are in free flight (nreal=0 at steps 500..2000).')
fl, S = build(((0, 0, 0.0055), (0.0098, 0, 0.0055), (0.0049, 0.0002, 0.0140)))
run('r9', S, 2000, 500)
print('# r9b (added variant, sustained contacts): same floor/material/engines; spheres moved off the floor diagonal and')
print('# placed without overlap: s0 (0,-0.02,0.005) and s1 (0.0101,-0.02,0.005) touch the floor exactly (facet contact')
print('# appears after the first step), s2 (0.00505,-0.0198,0.0137) is 6.1e-5 m above contact with s0 and s1 and falls')
print('# into the groove. All floor contacts are with facet 0 only. 3000 steps, output every 250 steps.')
fl, S = build(((0, -0.02, 0.005), (0.0101, -0.02, 0.005), (0.00505, -0.0198, 0.0137)))
run('r9b', S, 3000, 250)
