# The Yade version of scenes/drum_15pct.ron's model, shared by the Yade scripts that run it:
# benches/reference/yade_drum.py (speed harness), tests/reference/yade/drum_power.py (full-drum power) and
# tests/reference/yade/slice/slice_power.py (slice study). Materials (PHYSICS.md sections 1 and 4: cohesive fragile
# grains, non-cohesive CohFrictMat steel walls, so wall contacts are CohFrictPhys with correct facet torques), the
# facets of REF_DIR/trough.stl and agitator.stl, the spheres of REF_DIR/cloud.txt, and the engine loop of PHYSICS.md
# section 0 (RotationEngine about the drum axis through the origin, at rest until a script sets its speed).
#
# Under `yade -x`, a script finds this file with `sys.path.insert(0, <repo>/benches/reference)`.
import math
import os

from yade import *  # noqa: F401,F403  (O, Vector3 and the engine and material classes)
from yade import ymport, utils


def steel_material(friction_deg, label):
    """Non-cohesive CohFrictMat steel (Table II) with the given friction angle."""
    return CohFrictMat(young=200e9, poisson=0.3, density=7750.0, frictionAngle=math.radians(friction_deg),
                       isCohesive=False, normalCohesion=0.0, shearCohesion=0.0, fragile=True,
                       momentRotationLaw=False, label=label)


def build(ref_dir, dt, trough_friction_deg=None):
    """Materials, facets, spheres, engines and O.dt; returns the agitator's body ids. `trough_friction_deg`: the
    trough (trough.stl) gets a steel of its own with that friction angle (None: the agitator's steel, 40.1 deg)."""
    grain = O.materials.append(CohFrictMat(young=20e6, poisson=0.3, density=2092.0, frictionAngle=math.radians(40.3),
                                           isCohesive=True, normalCohesion=61e3, shearCohesion=61e3, fragile=True,
                                           momentRotationLaw=False, label="millet"))
    steel = O.materials.append(steel_material(40.1, "steel"))
    trough_steel = steel if trough_friction_deg is None else O.materials.append(
        steel_material(trough_friction_deg, "trough_steel"))
    O.bodies.append(ymport.stl(os.path.join(ref_dir, "trough.stl"), material=trough_steel))
    agitator_ids = O.bodies.append(ymport.stl(os.path.join(ref_dir, "agitator.stl"), material=steel))
    with open(os.path.join(ref_dir, "cloud.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            x, y, z, r = map(float, line.split())
            O.bodies.append(utils.sphere((x, y, z), r, material=grain))
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),  # verletDist default -0.5 = 0.5 r_min
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Facet_Sphere_ScGeom6D()],
            [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(label="ip2"), Ip2_FrictMat_FrictMat_FrictPhys()],
            [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(), Law2_ScGeom_FrictPhys_CundallStrack()],
        ),
        RotationEngine(ids=agitator_ids, rotationAxis=(1, 0, 0), angularVelocity=0.0, rotateAroundZero=True,
                       zeroPoint=(0, 0, 0), label="rot"),
        NewtonIntegrator(damping=0.2, gravity=(0, 0, -9.81), label="newton"),
    ]
    O.dt = dt
    return agitator_ids


def engine(cls):
    """The engine of class `cls` in O.engines."""
    return [e for e in O.engines if isinstance(e, cls)][0]


def ip2_functor():
    """The cohesive Ip2 functor (its setCohesionNow / setCohesionOnNewContacts flags start the bonds)."""
    return [f for f in engine(InteractionLoop).physDispatcher.functors
            if isinstance(f, Ip2_CohFrictMat_CohFrictMat_CohFrictPhys)][0]


def bonds():
    """Real contacts with an unbroken bond."""
    return sum(1 for i in O.interactions if i.isReal and isinstance(i.phys, CohFrictPhys) and not i.phys.cohesionBroken)


def contacts():
    """Real contacts: (grain-grain, grain-wall)."""
    gg = gw = 0
    for i in O.interactions:
        if i.isReal:
            if isinstance(O.bodies[i.id1].shape, Facet) or isinstance(O.bodies[i.id2].shape, Facet):
                gw += 1
            else:
                gg += 1
    return gg, gw
