# Yade 2023.02a reference for the mixing power of the full paper drum (scenes/drum_15pct.ron).
#
# The scene is built exactly as benches/reference/yade_drum.py builds it (same materials, the same facets from
# benches/reference/gen_stl.py, the same engine list, dt = 3.58e-5 s, the 3713-sphere cloud of gen_cloud.py),
# but with the scene's full protocol instead of the harness's 0.5 s settle:
#
#   MODE=deposit  deposit with NewtonIntegrator damping 0.2, agitator at rest, until utils.unbalancedForce() < 1e-3
#                 (checked every 200 steps) or 6.0 s simulated; then ip2.setCohesionNow = True and
#                 ip2.setCohesionOnNewContacts = True, one step, count the bonds, and O.save the bonded bed.
#   MODE=mix      (one speed per process, SPEED in rev/s) load that bed, damping 0, agitator at 2*pi*SPEED rad/s
#                 about +x through the origin (the harness's RotationEngine), SPINUP_REVS (0.5) revolutions of
#                 spin-up, then MEASURE_REVS (3) revolutions with the shaft torque recorded every step.
#   MODE=check    a short test of the torque measurement (see "Torque" below) on a short-settled bed; not a reference.
#
#   cd benches/reference && python3 gen_stl.py /tmp/yade_drum_power && python3 gen_cloud.py /tmp/yade_drum_power
#   REF_DIR=/tmp/yade_drum_power MODE=deposit yade -j1 -n -x tests/reference/yade/drum_power.py
#   REF_DIR=/tmp/yade_drum_power MODE=mix SPEED=0.48 yade -j1 -n -x tests/reference/yade/drum_power.py
#
# Environment: REF_DIR (folder with trough.stl, agitator.stl, cloud.txt; the bed is written there as bed.yade.gz),
#   MODE (deposit | mix | check), SPEED (rev/s, mix only; default 0.48), SPINUP_REVS (0.5), MEASURE_REVS (3),
#   WINDOW_S (1.0, length of the batch-mean windows), UNBALANCED_TARGET (1e-3), MAX_DEPOSIT_S (6.0).
#
# Torque. The shaft torque is the x component, about the x axis through the origin, of the force the grains put on the
# agitator facets: T = sum over agitator facets b of e_x . (t_b + (x_b - 0) x f_b), with f_b, t_b from O.forces.
# This is utils.sumTorques(ids, (1,0,0), (0,0,0)) (C++). It is right here because every wall contact is a CohFrictPhys
# handled by Law2_ScGeom6D_CohFrictPhys_CohesionMoment, which applies the force at the true contact point
# (t_b = (c - x_b) x f_b; PHYSICS.md sections 2 and 7). The sum is read by a PyRunner placed right after the
# InteractionLoop, so x_b is still the facet position the forces were computed at. Yade's TorqueRecorder engine is
# NOT used: in 2023.02a it takes the lever arm as axis x (axis x (x_b - zeroPoint)), which is minus the perpendicular
# arm, so its lever term has the wrong sign (MODE=check prints it next to the two correct sums). Every CHECK_EVERY
# steps the mix run also recomputes T from the interactions, sum e_x . (c x -(Fn + Fs)) over real contacts with a
# facet of the agitator as id1, and prints the largest difference.
#
# Sign. The agitator turns at +omega about +x. T is the torque of the bed on the agitator; it opposes the motion, so it
# is negative. The drive must supply -T, and the power it delivers to the bed is P = -T * omega > 0 (grist's sign:
# negative torque, positive power).
#
# Output: one line per quantity group, "yade-drum-<what> key=value ...", for example
#   yade-drum speed=0.48 power_w=... torque_nm=... window_std_w=... windows=... bonds_end=... measure_s=...
import math
import os
import sys
import time

from yade import ymport, utils

# under `yade -x`, __file__ is yade's launcher: find benches/reference from the script's path or the working folder
for _d in [os.path.dirname(os.path.abspath(a)) for a in sys.argv if a.endswith("drum_power.py")] + [os.path.join(os.getcwd(), "tests", "reference", "yade")]:
    sys.path.insert(0, os.path.join(_d, "..", "..", "..", "benches", "reference"))
import yade_scene  # noqa: E402  (materials, facets, spheres, engines: the same scene as the speed harness)

REF = os.environ.get("REF_DIR", os.getcwd())
MODE = os.environ.get("MODE", "deposit")
SPEED = float(os.environ.get("SPEED", "0.48"))
SPINUP_REVS = float(os.environ.get("SPINUP_REVS", "0.5"))
MEASURE_REVS = float(os.environ.get("MEASURE_REVS", "3"))
WINDOW_S = float(os.environ.get("WINDOW_S", "1.0"))
TARGET = float(os.environ.get("UNBALANCED_TARGET", "1e-3"))
MAX_DEPOSIT_S = float(os.environ.get("MAX_DEPOSIT_S", "6.0"))
CHECK_EVERY = int(os.environ.get("CHECK_EVERY", "2000"))
DT = 3.58e-5  # Table III, fixed (scene time_step)
R_TROUGH = 0.125  # trough radius; the axis is the x axis, so the trough bottom is z = -0.125 m
BED = os.path.join(REF, "bed.yade.gz")
AXIS = Vector3(1, 0, 0)
ORIGIN = Vector3(0, 0, 0)


def say(line):
    print(line)
    sys.stdout.flush()


def build():
    """The shared scene (benches/reference/yade_scene.py) from REF_DIR's facets and cloud."""
    yade_scene.build(REF, DT)


engine, ip2_functor, bonds, contacts = yade_scene.engine, yade_scene.ip2_functor, yade_scene.bonds, yade_scene.contacts


def bed_facts():
    spheres = [b for b in O.bodies if isinstance(b.shape, Sphere)]
    mass = sum(b.state.mass for b in spheres)
    tops = [b.state.pos[2] + b.shape.radius for b in spheres]
    # grist's BedFacts::measure: the highest sphere top in each d_max x d_max column (x, y), then the median column
    col = 0.011
    columns = {}
    for b, t in zip(spheres, tops):
        key = (math.floor(b.state.pos[0] / col), math.floor(b.state.pos[1] / col))
        columns[key] = max(columns.get(key, -1e9), t)
    ctops = sorted(columns.values())
    median_top = ctops[len(ctops) // 2]
    return len(spheres), mass, max(tops) + R_TROUGH, median_top + R_TROUGH


def interaction_torque(agitator):
    """Shaft torque from the interactions: sum e_x . ((c - 0) x F_facet), F_facet = -(Fn + Fs) (the facet is id1)."""
    t = 0.0
    for i in O.interactions:
        if not i.isReal:
            continue
        if i.id1 in agitator:
            f = -(i.phys.normalForce + i.phys.shearForce)
            t += AXIS.dot(i.geom.contactPoint.cross(f))
        elif i.id2 in agitator:  # not expected (Ig2_Facet_Sphere puts the facet first)
            f = i.phys.normalForce + i.phys.shearForce
            t += AXIS.dot(i.geom.contactPoint.cross(f))
    return t


def deposit():
    build()
    newton = engine(NewtonIntegrator)
    ip2 = ip2_functor()
    t0 = time.time()
    max_steps = int(round(MAX_DEPOSIT_S / DT))
    done = 0
    unb = float("nan")
    next_print = 0.25
    while done < max_steps:
        k = min(200, max_steps - done)
        O.run(k, True)
        done += k
        unb = utils.unbalancedForce()
        if O.time >= next_print:
            say("yade-drum-deposit-progress t_s=%.3f unbalanced=%.4e wall_s=%.0f" % (O.time, unb, time.time() - t0))
            next_print += 0.25
        if unb < TARGET:
            break
    dep_time, dep_steps, dep_wall = O.time, done, time.time() - t0
    reached = int(unb < TARGET)
    gg0, gw0 = contacts()
    n, mass, h_max, h_median = bed_facts()
    ip2.setCohesionNow = True
    ip2.setCohesionOnNewContacts = True
    O.run(1, True)
    b1 = bonds()
    extra = 0
    while ip2.setCohesionNow and extra < 5:  # Yade clears the flag one step after it acted; never save it set
        O.run(1, True)
        extra += 1
    gg, gw = contacts()
    bw = sum(1 for i in O.interactions if i.isReal and not i.phys.cohesionBroken
             and (isinstance(O.bodies[i.id1].shape, Facet) or isinstance(O.bodies[i.id2].shape, Facet)))
    O.save(BED)
    say("yade-drum-deposit deposit_time_s=%.6f deposit_steps=%d unbalanced=%.4e target_reached=%d deposit_wall_s=%.1f"
        % (dep_time, dep_steps, unb, reached, dep_wall))
    say("yade-drum-bed particles=%d bed_mass_kg=%.5f fill_height_max_mm=%.2f fill_height_median_column_mm=%.2f"
        % (n, mass, h_max * 1e3, h_median * 1e3))
    say("yade-drum-bonds bonds_at_activation=%d bonds_after_extra_steps=%d extra_steps=%d wall_bonds=%d "
        "contacts_grain_grain=%d contacts_grain_wall=%d contacts_before_activation_grain_grain=%d "
        "contacts_before_activation_grain_wall=%d setCohesionNow=%d setCohesionOnNewContacts=%d"
        % (b1, bonds(), extra, bw, gg, gw, gg0, gw0, int(ip2.setCohesionNow), int(ip2.setCohesionOnNewContacts)))
    say("yade-drum-saved bed=%s iter=%d time_s=%.6f" % (BED, O.iter, O.time))


class Recorder:
    """Per-step torque accumulation (driven by a PyRunner right after the InteractionLoop)."""

    def __init__(self, agitator, omega, window_steps):
        self.ids = list(agitator)
        self.idset = set(agitator)
        self.omega = omega
        self.window_steps = window_steps
        self.on = False
        self.sum_t = 0.0
        self.steps = 0
        self.win_sum = 0.0
        self.win_steps = 0
        self.window_means_w = []
        self.samples_w = []  # instantaneous power at the end of each window (the paper's once-per-second samples)
        self.max_check_diff = 0.0
        self.max_check_rel = 0.0
        self.checks = 0
        self.min_t = float("inf")
        self.max_t = float("-inf")
        self.trace = []  # torque of every measured step [N m]

    def step(self):
        if not self.on:
            return
        t = utils.sumTorques(self.ids, AXIS, ORIGIN)
        self.sum_t += t
        self.steps += 1
        self.trace.append(t)
        self.min_t = min(self.min_t, t)
        self.max_t = max(self.max_t, t)
        self.win_sum += t
        self.win_steps += 1
        if self.win_steps == self.window_steps:
            self.window_means_w.append(-self.win_sum / self.win_steps * self.omega)
            self.samples_w.append(-t * self.omega)
            say("yade-drum-window speed=%g k=%d t_end_s=%.4f power_w=%.4f sample_power_w=%.4f"
                % (SPEED, len(self.window_means_w), self.steps * DT, self.window_means_w[-1], self.samples_w[-1]))
            self.win_sum = 0.0
            self.win_steps = 0
        if self.steps % CHECK_EVERY == 1:
            ti = interaction_torque(self.idset)
            d = abs(ti - t)
            self.max_check_diff = max(self.max_check_diff, d)
            self.max_check_rel = max(self.max_check_rel, d / max(abs(ti), 1e-12))
            self.checks += 1


def mix():
    O.load(BED)
    newton = engine(NewtonIntegrator)
    rot = engine(RotationEngine)
    ip2 = ip2_functor()
    agitator = list(rot.ids)
    omega = 2 * math.pi * SPEED
    newton.damping = 0.0
    rot.angularVelocity = omega
    b0 = bonds()
    rec = Recorder(agitator, omega, int(round(WINDOW_S / DT)))
    global drum_rec
    drum_rec = rec
    loop_at = O.engines.index(engine(InteractionLoop))
    O.engines = O.engines[:loop_at + 1] + [PyRunner(command="drum_rec.step()", iterPeriod=1, label="torque")] \
        + O.engines[loop_at + 1:]
    spin_steps = int(round(SPINUP_REVS / SPEED / DT))
    measure_steps = int(round(MEASURE_REVS / SPEED / DT))
    say("yade-drum-start speed=%g omega_rad_s=%.6f spinup_steps=%d measure_steps=%d window_steps=%d bonds_start=%d "
        "agitator_facets=%d damping=%g setCohesionNow=%d setCohesionOnNewContacts=%d"
        % (SPEED, omega, spin_steps, measure_steps, rec.window_steps, b0, len(agitator), newton.damping,
           int(ip2.setCohesionNow), int(ip2.setCohesionOnNewContacts)))
    t0 = time.time()
    O.run(spin_steps, True)
    spin_wall = time.time() - t0
    b_spin = bonds()
    rec.on = True
    t1 = time.time()
    # run in chunks so that progress shows in the log
    left = measure_steps
    chunk = int(round(0.5 / DT))
    while left > 0:
        k = min(chunk, left)
        O.run(k, True)
        left -= k
        say("yade-drum-progress speed=%g measured_s=%.3f mean_power_w=%.4f bonds=%d wall_s=%.0f"
            % (SPEED, rec.steps * DT, -rec.sum_t / max(rec.steps, 1) * omega, bonds(), time.time() - t1))
    measure_wall = time.time() - t1
    torque = rec.sum_t / rec.steps
    power = -torque * omega
    w = rec.window_means_w
    if len(w) >= 2:
        m = sum(w) / len(w)
        wstd = math.sqrt(sum((x - m) ** 2 for x in w) / (len(w) - 1))
    else:
        wstd = float("nan")
    # batch means over whole revolutions (the only kind with more than one batch at 1.58 rev/s and 3 revolutions)
    rev_steps = int(round(1.0 / SPEED / DT))
    revs = [-sum(rec.trace[k:k + rev_steps]) / rev_steps * omega
            for k in range(0, len(rec.trace) - rev_steps + 1, rev_steps)]
    if len(revs) >= 2:
        rm = sum(revs) / len(revs)
        rstd = math.sqrt(sum((x - rm) ** 2 for x in revs) / (len(revs) - 1))
    else:
        rstd = float("nan")
    trace_path = os.path.join(REF, "torque_trace_%g.txt" % SPEED)
    with open(trace_path, "w") as f:
        f.write("# torque_x [N m] on the agitator at every measured step, dt = %g s, speed %g rev/s\n" % (DT, SPEED))
        f.write("\n".join("%.6e" % t for t in rec.trace) + "\n")
    kept = [p for p in rec.samples_w if 0.0 < p <= 100.0]
    paper = sum(kept) / len(kept) if kept else float("nan")
    gg, gw = contacts()
    say("yade-drum speed=%g power_w=%.4f torque_nm=%.5f window_std_w=%.4f windows=%d bonds_start=%d bonds_end=%d "
        "measure_s=%.4f" % (SPEED, power, torque, wstd, len(w), b0, bonds(), rec.steps * DT))
    say("yade-drum-extra speed=%g bonds_after_spinup=%d paper_style_power_w=%.4f paper_samples=%d paper_dropped=%d "
        "torque_min_nm=%.4f torque_max_nm=%.4f contacts_grain_grain_end=%d contacts_grain_wall_end=%d"
        % (SPEED, b_spin, paper, len(rec.samples_w), len(rec.samples_w) - len(kept), rec.min_t, rec.max_t, gg, gw))
    say("yade-drum-revs speed=%g rev_std_w=%.4f revs=%d rev_means_w=%s trace=%s"
        % (SPEED, rstd, len(revs), ",".join("%.3f" % x for x in revs), trace_path))
    say("yade-drum-torquecheck speed=%g checks=%d max_abs_diff_nm=%.3e max_rel_diff=%.3e"
        % (SPEED, rec.checks, rec.max_check_diff, rec.max_check_rel))
    say("yade-drum-wall speed=%g spinup_wall_s=%.1f measure_wall_s=%.1f total_wall_s=%.1f"
        % (SPEED, spin_wall, measure_wall, spin_wall + measure_wall))


def check():
    """Torque measurement check: a 0.1 s settle, bond, then 400 steps at 1.58 rev/s; compare the three sums."""
    build()
    O.run(int(round(0.1 / DT)), True)
    ip2 = ip2_functor()
    ip2.setCohesionNow = True
    ip2.setCohesionOnNewContacts = True
    newton = engine(NewtonIntegrator)
    rot = engine(RotationEngine)
    agitator = list(rot.ids)
    aset = set(agitator)
    newton.damping = 0.0
    rot.angularVelocity = 2 * math.pi * 1.58
    tr = TorqueRecorder(ids=agitator, rotationAxis=(1, 0, 0), zeroPoint=(0, 0, 0),
                        file=os.path.join(REF, "torque_recorder.txt"), iterPeriod=1, label="trec")
    O.engines = O.engines + [tr]  # after NewtonIntegrator: right after the InteractionLoop it throws
    # "ForceContainer not thread-synchronized" (it reads O.forces without sync())
    O.run(200, True)
    worst = 0.0
    for k in range(20):
        O.run(1, True)  # the TorqueRecorder ran after this step's InteractionLoop; O.forces still hold this step
        # positions have moved by one Newton step since; the sums below use the moved facet centres (tiny shift)
        s = utils.sumTorques(agitator, AXIS, ORIGIN)
        m = 0.0
        for b in agitator:
            p = O.bodies[b].state.pos
            m += AXIS.dot(O.forces.t(b) + p.cross(O.forces.f(b)))
        ti = interaction_torque(aset)
        worst = max(worst, abs(s - ti) / max(abs(ti), 1e-12))
        if k % 5 == 0:
            say("yade-drum-check iter=%d torque_recorder=%.6f sumTorques=%.6f python_sum=%.6f interactions=%.6f"
                % (O.iter, tr.totalTorque, s, m, ti))
    # speed of the two per-step options
    t0 = time.time()
    for k in range(200):
        utils.sumTorques(agitator, AXIS, ORIGIN)
    t1 = time.time()
    for k in range(20):
        m = 0.0
        for b in agitator:
            p = O.bodies[b].state.pos
            m += AXIS.dot(O.forces.t(b) + p.cross(O.forces.f(b)))
    t2 = time.time()
    t3 = time.time()
    O.run(200, True)
    t4 = time.time()
    say("yade-drum-check sumTorques_vs_interactions_max_rel=%.3e sumTorques_us=%.1f python_sum_us=%.1f step_us=%.1f"
        % (worst, (t1 - t0) / 200 * 1e6, (t2 - t1) / 20 * 1e6, (t4 - t3) / 200 * 1e6))


if MODE == "deposit":
    deposit()
elif MODE == "mix":
    mix()
elif MODE == "check":
    check()
else:
    raise SystemExit("MODE must be deposit, mix or check")
