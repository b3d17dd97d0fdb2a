# Yade 2023.02a version of scenes/drum_15pct.ron for the speed comparison (benches/reference/README.md).
#
#   cd benches/reference && python3 gen_stl.py && python3 gen_cloud.py
#   BENCH_STEPS=2000 yade -j1 -n -x yade_drum.py
#
# Environment: BENCH_STEPS (timed steps, default 2000), WARMUP_STEPS (default 200),
#   SETTLE_TIME (deposition time before bonding [s], default 0.5), REST_STEPS (steps after bonding, default 200),
#   SPEED (rev/s, default 0.95), REF_DIR (folder with trough.stl, agitator.stl, cloud.txt; default: cwd),
#   YADE_BED_CACHE (1 = cache the deposited, bonded bed in REF_DIR/.yade_cache and reuse it, as grist does; 0 = off).
# Prints one line: yade particles=<n> steps=<N> seconds=<s> us_per_particle_step=<x>
import hashlib
import math
import os
import sys
import time

from yade import ymport, utils

# under `yade -x`, __file__ is yade's launcher: look next to the script as given on the command line, and in the cwd
for _d in [os.path.dirname(os.path.abspath(a)) for a in sys.argv if a.endswith("yade_drum.py")] + [os.getcwd()]:
    sys.path.insert(0, _d)
import yade_scene  # noqa: E402  (materials, facets, spheres, engines)

REF = os.environ.get("REF_DIR", os.getcwd())
N = int(os.environ.get("BENCH_STEPS", "2000"))
WARMUP = int(os.environ.get("WARMUP_STEPS", "200"))
SETTLE_TIME = float(os.environ.get("SETTLE_TIME", "0.5"))
REST = int(os.environ.get("REST_STEPS", "200"))
SPEED = float(os.environ.get("SPEED", "0.95"))
DT = 3.58e-5  # Table III, fixed (scene time_step)

def build_and_deposit():
    """Facets, spheres, engines; deposit; bond. Returns (sphere ids, facet count, info string)."""
    yade_scene.build(REF, DT)

    # Deposition: agitator at rest, Yade's default damping 0.2, for SETTLE_TIME or until unbalanced force < 1e-3.
    t0 = time.time()
    settle_steps = int(round(SETTLE_TIME / DT))
    done = 0
    while done < settle_steps:
        k = min(200, settle_steps - done)
        O.run(k, True)
        done += k
        unb = utils.unbalancedForce()
        if done % 2000 == 0:
            print("yade-settle t=%.3f s unbalanced=%.3e" % (O.time, unb))
        if unb < 1e-3:
            break
    # Bond every contact now and every new contact from here on (the paper's protocol), then rest a little.
    ip2 = yade_scene.ip2_functor()
    ip2.setCohesionNow = True
    ip2.setCohesionOnNewContacts = True
    O.run(REST, True)
    bonds = sum(1 for i in O.interactions if i.isReal and not i.phys.cohesionBroken)
    info = "settle_steps=%d unbalanced=%.3e bonds_at_activation=%d deposition_wall_s=%.1f" % (
        done, unb, bonds, time.time() - t0)
    return info


def cache_path():
    """The deposited bed is cached like grist's .grist_cache: keyed on the inputs that determine it."""
    if os.environ.get("YADE_BED_CACHE", "1") == "0":
        return None
    h = hashlib.sha1()
    for name in ("cloud.txt", "trough.stl", "agitator.stl", "yade_drum.py", "yade_scene.py"):
        with open(os.path.join(REF, name), "rb") as f:
            h.update(f.read())
    h.update(("%r %r %r" % (SETTLE_TIME, REST, DT)).encode())
    return os.path.join(REF, ".yade_cache", "bed-%s.yade.gz" % h.hexdigest()[:16])


path = cache_path()
if path and os.path.exists(path):
    O.load(path)
    with open(path + ".info") as f:
        info = f.read().strip() + " from_cache=1"
else:
    info = build_and_deposit() + " from_cache=0"
    if path:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        O.save(path)
        with open(path + ".info", "w") as f:
            f.write(info.replace(" from_cache=0", "") + "\n")
newton = [e for e in O.engines if isinstance(e, NewtonIntegrator)][0]
rot = [e for e in O.engines if isinstance(e, RotationEngine)][0]
sphere_ids = [b.id for b in O.bodies if isinstance(b.shape, Sphere)]
n_facets = sum(1 for b in O.bodies if isinstance(b.shape, Facet))

# Mixing: damping 0, agitator at SPEED rev/s about +x; warm-up, then the timed steps.
newton.damping = 0.0
rot.angularVelocity = 2 * math.pi * SPEED
O.run(WARMUP, True)


contacts = yade_scene.contacts


c0 = contacts()
t0 = time.time()
O.run(N, True)
sec = time.time() - t0

n = len(sphere_ids)
c1 = contacts()
bonded = sum(1 for i in O.interactions if i.isReal and not i.phys.cohesionBroken)
print("yade-info facets=%d %s timed_contacts_grain_grain=%d->%d timed_contacts_grain_wall=%d->%d bonded_after=%d"
      % (n_facets, info, c0[0], c1[0], c0[1], c1[1], bonded))
print("yade particles=%d steps=%d seconds=%.4f us_per_particle_step=%.4f" % (n, N, sec, sec / (n * N) * 1e6))
