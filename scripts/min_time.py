"""Independent check of flexmb's minimum-time maneuver of the three-beam example (design time only).

The zero-order (rigid) three-beam system is written here from scratch, not taken from flexmb:
three uniform rods in the plane, generalized coordinates q = (x, y, phi1, phi2, phi3) (beam 1's
middle, the three beams' angles), beams 2 and 3 on free hinges at beam 1's ends, the torque u
about z on beam 1; kinetic energy

    T = sum_i 1/2 m_i |c_i'|^2 + 1/2 I_i phi_i'^2,   I_i = m_i (L_i^2 / 12 + d_i^2 / 16)

(the d^2/16 term is the circular section's rotary inertia, as in the paper's eq. 83), and the
equations of motion M(q) q'' = Q - (d/dq (M q') q' - dT/dq), Q = (0, 0, u, 0, 0), are formed by
CasADi's automatic differentiation of T (Lagrange's equations).

The minimum-time problem  min T  s.t.  |u| <= max_torque, rest at t = 0, beam 1 turned by the
target angle and every beam at rest at T (the outer beams' angles free, as flexmb's `[maneuver]`)
is solved twice with IPOPT (shipped with casadi):

1. direct multiple shooting on a uniform grid, u piecewise constant (no switching structure
   assumed), from several starting guesses: gives T and where u changes sign;
2. the switching structure found in 1 is refined: arcs of constant u = +-max_torque with free
   durations (multiple shooting inside each arc), min sum of durations: gives T and the switch
   times to the integrator's accuracy (`--switches S1,.. --t T --sign SIGN`);
3. bang-singular-bang (`--singular T_A,T_B --cells K --switches .. --t T --sign SIGN
   --after-sign SIGN [--u U1,..,UK]`): bang arcs of free durations before and after a free arc
   of free duration, on which u is piecewise constant on K equal cells with values free within
   the bounds; min T. Where the optimum has a singular arc this is the structure that meets
   Pontryagin's conditions (flexmb's `maneuver::design_singular`). NOTE: on the three-beam scene
   IPOPT (limited-memory Hessian) does not stay at flexmb's design even started from it: the free
   arc is flat in T and it ends at a bang-bang local minimum (README "Maneuver design").

Usage: python3 scripts/min_time.py MODEL.toml [--json]   (PYTHONPATH must hold casadi 3.6.7, e.g.
target/flexmb-python, which the build installs). Reads the beams' length, diameter and density,
the torquer's max_torque and the `[maneuver]` target angle of beam 1 from the model file; the
scene must be the three-beam layout (a centre beam with two beams hinged at its ends).
Prints a summary; with --json, one JSON line at the end.
"""
import json
import math
import sys
import tomllib

import casadi as ca


def model_data(path):
    with open(path, "rb") as f:
        m = tomllib.load(f)
    bodies = m["body"]
    if len(bodies) != 3 or any(b.get("kind") != "beam" for b in bodies):
        sys.exit(f"{path}: min_time.py handles the three-beam layout only (three beams)")
    b1, b2, b3 = bodies
    if b1.get("xi") != [-0.5, 0.5] or b2.get("hinge_xi") != 0.5 or b3.get("hinge_xi") != -0.5:
        sys.exit(f"{path}: expected beam 1 with xi = [-0.5, 0.5] and beams 2, 3 hinged at +-0.5")
    beams = []
    for b in bodies:
        area = math.pi * b["diameter"] ** 2 / 4.0
        mass = b["density"] * area * b["length"]
        inertia = mass * (b["length"] ** 2 / 12.0 + b["diameter"] ** 2 / 16.0)
        beams.append((mass, b["length"], inertia))
    phi3_0 = b3.get("initial", {}).get("theta", [0.0, 0.0, 0.0])[2]
    tq = m["torquer"][0]
    target = None
    for t in m["maneuver"]["target"]:
        if t["body"] == b1["name"]:
            target = math.radians(t["theta_deg"][2])
    if target is None:
        sys.exit(f"{path}: `[maneuver]` has no target angle for `{b1['name']}`")
    return beams, phi3_0, tq["max_torque"], target


def dynamics(beams):
    """z = (q, q') -> z' for the torque u (CasADi Function)."""
    q = ca.SX.sym("q", 5)
    qd = ca.SX.sym("qd", 5)
    u = ca.SX.sym("u")
    (m1, l1, i1), (m2, l2, i2), (m3, l3, i3) = beams
    e = lambda a: ca.vertcat(ca.cos(a), ca.sin(a))
    c1 = q[0:2]
    c2 = c1 + 0.5 * l1 * e(q[2]) + 0.5 * l2 * e(q[3])
    c3 = c1 - 0.5 * l1 * e(q[2]) + 0.5 * l3 * e(q[4])
    kinetic = 0
    for c, m, i, phi in ((c1, m1, i1, 2), (c2, m2, i2, 3), (c3, m3, i3, 4)):
        v = ca.jtimes(c, q, qd)
        kinetic += 0.5 * m * ca.dot(v, v) + 0.5 * i * qd[phi] ** 2
    p = ca.gradient(kinetic, qd)
    mass = ca.jacobian(p, qd)
    force = ca.vertcat(0, 0, u, 0, 0)
    rhs = force - ca.jtimes(p, q, qd) + ca.gradient(kinetic, q)
    qdd = ca.solve(mass, rhs)
    z = ca.vertcat(q, qd)
    return ca.Function("f", [z, u], [ca.vertcat(qd, qdd)])


def rk4(f, substeps):
    z = ca.MX.sym("z", 10)
    u = ca.MX.sym("u")
    h = ca.MX.sym("h")
    zk = z
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(zk, u)
        k2 = f(zk + 0.5 * dt * k1, u)
        k3 = f(zk + 0.5 * dt * k2, u)
        k4 = f(zk + dt * k3, u)
        zk = zk + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("step", [z, u, h], [zk])


IPOPT = {"expand": True, "ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
         "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 3000}


def terminal(z, phi1_0, target):
    """Beam 1 turned by the target, every beam at rest. The rates of x, y follow (the linear
    momentum stays zero), and so does phi2' - phi3' on this scene: it is symmetric under the
    half turn about beam 1's middle that swaps beams 2 and 3, and so is every motion from rest
    under a torque on beam 1. Asked for as well, it would be a dependent constraint IPOPT
    rejects; the end rates of all five coordinates are printed instead."""
    return ca.vertcat(z[2] - phi1_0 - target, z[7], z[8] + z[9])


def grid_solve(f, z0, umax, target, n, t0, u0, t_ref):
    """Stage 1: uniform grid of n intervals, u piecewise constant, free T."""
    step = rk4(f, 3)
    opti = ca.Opti()
    t = opti.variable()
    u = opti.variable(n)
    z = opti.variable(10, n + 1)
    opti.minimize(t)
    opti.subject_to(z[:, 0] == z0)
    for k in range(n):
        opti.subject_to(z[:, k + 1] == step(z[:, k], u[k], t / n))
    opti.subject_to(terminal(z[:, n], z0[2], target) == 0)
    opti.subject_to(opti.bounded(-umax, u, umax))
    opti.subject_to(opti.bounded(0.4 * t_ref, t, 1.5 * t_ref))
    opti.set_initial(t, t0)
    opti.set_initial(u, [u0(t0 * (k + 0.5) / n, t0) for k in range(n)])
    # a consistent state guess: the initial-guess control simulated
    zk = ca.DM(z0)
    for k in range(n + 1):
        opti.set_initial(z[:, k], zk)
        if k < n:
            zk = step(zk, u0(t0 * (k + 0.5) / n, t0), t0 / n)
    opti.solver("ipopt", IPOPT)
    try:
        sol = opti.solve()
    except RuntimeError:
        return None
    return float(sol.value(t)), [float(v) for v in sol.value(u)]


def arcs_of(u, umax, t):
    """(first sign, switch-time estimates) of a grid solution: an interval with u strictly
    between the bounds holds a switch where its mean puts it; a jump between neighbours is a
    switch at their common end."""
    h = t / len(u)
    sign = 1.0 if u[0] > 0 else -1.0
    cur = sign
    switches = []
    for k, v in enumerate(u):
        s = v / umax * cur
        if s >= 0.999:
            continue
        a = 0.0 if s <= -0.999 else 0.5 * (1.0 + s)
        switches.append((k + a) * h)
        cur = -cur
    return sign, switches


def simulate(step, z0, pieces):
    """End state after `pieces` = [(u, duration, intervals), ..] (RK4, symbolic or numeric)."""
    z = z0
    for u, d, n in pieces:
        for _ in range(n):
            z = step(z, u, d / n)
    return z


def arc_integrator(f):
    """One arc of constant u and duration d: z' = d f(z, u) on [0, 1] (CVODES, rtol 1e-12,
    forward sensitivities for IPOPT's gradients)."""
    z = ca.MX.sym("z", 10)
    p = ca.MX.sym("p", 2)
    dae = {"x": z, "p": p, "ode": p[0] * f(z, p[1])}
    return ca.integrator("arc", "cvodes", dae, 0.0, 1.0,
                         {"abstol": 1e-14, "reltol": 1e-12, "max_num_steps": 100000})


def arc_solve(f, z0, umax, target, sign, durations0):
    """Stage 2: arcs of u = sign * umax, alternating, with free durations (>= 0), min sum of
    durations, each arc integrated by CVODES."""
    arc = arc_integrator(f)
    opti = ca.Opti()
    d = opti.variable(len(durations0))
    opti.minimize(ca.sum1(d))
    opti.subject_to(d >= 0)
    z = ca.DM(z0)
    for a in range(len(durations0)):
        z = arc(x0=z, p=ca.vertcat(d[a], sign * umax * (-1.0) ** a))["xf"]
    opti.subject_to(terminal(z, z0[2], target) == 0)
    opti.set_initial(d, durations0)
    opti.solver("ipopt", dict(IPOPT, **{"expand": False,
                                        "ipopt.hessian_approximation": "limited-memory",
                                        "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-11}))
    try:
        sol = opti.solve()
    except RuntimeError as e:
        print(f"  IPOPT failed: {e}")
        return None
    print(f"  IPOPT: {sol.stats()['iter_count']} iterations, {sol.stats()['return_status']}")
    dv = [float(x) for x in sol.value(d)]
    acc, sw = 0.0, []
    for x in dv[:-1]:
        acc += x
        sw.append(acc)
    return {"t_final": sum(dv), "switches": sw, "durations": dv,
            "end": [float(x) for x in sol.value(z)]}


def singular_solve(f, z0, umax, target, sign, before, arc, cells0, after_sign, after):
    """Stage 3, bang-singular-bang: arcs at +-umax (alternating from `sign`) of free durations
    `before`, then a free arc of free duration `arc` on which u is piecewise constant on
    len(cells0) equal cells, each value free within the bounds, then arcs at +-umax (alternating
    from `after_sign`) of free durations `after`; min total duration, each piece by CVODES."""
    arcf = arc_integrator(f)
    opti = ca.Opti()
    nb, na, k = len(before), len(after), len(cells0)
    db = opti.variable(nb)
    ds = opti.variable()
    da = opti.variable(na)
    u = opti.variable(k)
    opti.minimize(ca.sum1(db) + ds + ca.sum1(da))
    opti.subject_to(db >= 0)
    opti.subject_to(da >= 0)
    opti.subject_to(ds >= 0)
    opti.subject_to(opti.bounded(-umax, u, umax))
    z = ca.DM(z0)
    for a in range(nb):
        z = arcf(x0=z, p=ca.vertcat(db[a], sign * umax * (-1.0) ** a))["xf"]
    for c in range(k):
        z = arcf(x0=z, p=ca.vertcat(ds / k, u[c]))["xf"]
    for a in range(na):
        z = arcf(x0=z, p=ca.vertcat(da[a], after_sign * umax * (-1.0) ** a))["xf"]
    opti.subject_to(terminal(z, z0[2], target) == 0)
    opti.set_initial(db, before)
    opti.set_initial(ds, arc)
    opti.set_initial(da, after)
    opti.set_initial(u, cells0)
    opti.solver("ipopt", dict(IPOPT, **{"expand": False,
                                        "ipopt.hessian_approximation": "limited-memory",
                                        "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-11}))
    try:
        sol = opti.solve()
    except RuntimeError as e:
        print(f"  IPOPT failed: {e}")
        return None
    print(f"  IPOPT: {sol.stats()['iter_count']} iterations, {sol.stats()['return_status']}")
    b = [float(x) for x in ca.vertcat(sol.value(db)).full().ravel()]
    a = [float(x) for x in ca.vertcat(sol.value(da)).full().ravel()]
    s = float(sol.value(ds))
    t_a = sum(b)
    acc, sw = 0.0, []
    for x in b[:-1]:
        acc += x
        sw.append(acc)
    acc = t_a + s
    for x in a[:-1]:
        acc += x
        sw.append(acc)
    return {"t_final": t_a + s + sum(a), "t_a": t_a, "t_b": t_a + s, "switches": sw,
            "cells": [float(x) for x in ca.vertcat(sol.value(u)).full().ravel()],
            "end": [float(x) for x in sol.value(z)]}


def report(label, r):
    print(f"{label}: T = {r['t_final']:.9f} s, switches {[round(x, 9) for x in r['switches']]}")
    end = r["end"]
    print(f"    end: phi1 = {math.degrees(end[2]):.9f} deg, rates {[float('%.1e' % x) for x in end[5:]]}")


def main():
    args = sys.argv[1:]
    if not args or args[0].startswith("--"):
        sys.exit(__doc__)
    path = args[0]
    opts = dict(zip(args[1::2], args[2::2])) if len(args) > 1 else {}
    beams, phi3_0, umax, target = model_data(path)
    f = dynamics(beams)
    z0 = [0.0, 0.0, 0.0, 0.0, phi3_0, 0.0, 0.0, 0.0, 0.0, 0.0]
    m_tot = sum(b[0] for b in beams)
    i_tot = sum(b[2] for b in beams) + beams[1][0] * (0.5 * beams[0][1] + 0.5 * beams[1][1]) ** 2 \
        + beams[2][0] * (0.5 * beams[0][1] + 0.5 * beams[2][1]) ** 2
    t_rigid = 2.0 * math.sqrt(target * i_tot / umax)
    print(f"three beams: masses {[round(b[0], 6) for b in beams]} kg, total {m_tot:.6f} kg, "
          f"straight-line inertia {i_tot:.3f} kg m^2, rigid-body time {t_rigid:.4f} s")
    result = {}
    if "--singular" in opts:
        # stage 3 only: --singular T_A,T_B --cells K --switches S1,..(before T_A; after T_B)
        # --t T --sign SIGN --after-sign SIGN --u U1,..,UK (guesses, N m)
        t_a, t_b = (float(x) for x in opts["--singular"].split(","))
        t_guess = float(opts["--t"])
        sw = [float(x) for x in opts.get("--switches", "").split(",") if x]
        k = int(opts["--cells"])
        cells0 = [float(x) for x in opts["--u"].split(",")] if "--u" in opts else [0.0] * k
        if len(cells0) != k:
            sys.exit(f"--u has {len(cells0)} values for --cells {k}")
        e = [0.0] + [x for x in sw if x < t_a] + [t_a]
        before = [b - a for a, b in zip(e, e[1:])]
        e = [t_b] + [x for x in sw if x > t_b] + [t_guess]
        after = [b - a for a, b in zip(e, e[1:])]
        r = singular_solve(f, z0, umax, target, float(opts.get("--sign", "-1")), before,
                           t_b - t_a, cells0, float(opts.get("--after-sign", "-1")), after)
        if r is None:
            sys.exit("stage 3 did not converge")
        print(f"bang-singular-bang, {k} cells (CVODES rtol 1e-12): T = {r['t_final']:.10f} s, "
              f"switches {[round(x, 9) for x in r['switches']]}, free arc "
              f"[{r['t_a']:.6f}, {r['t_b']:.6f}] s, cells {[round(x, 3) for x in r['cells']]} N m")
        end = r["end"]
        print(f"    end: phi1 = {math.degrees(end[2]):.9f} deg, rates {[float('%.1e' % x) for x in end[5:]]}")
        result["singular"] = r
        # one line for scripts and tests: T, t_a, t_b, the switch times, the cell torques
        print("SINGULAR " + " ".join(repr(x) for x in [r["t_final"], r["t_a"], r["t_b"]]
                                     + r["switches"] + r["cells"]))
    elif "--switches" in opts:
        # stage 2 only, from the given first sign and switch-time guesses
        sign = float(opts.get("--sign", "-1"))
        guess = [float(x) for x in opts["--switches"].split(",")]
        t_guess = float(opts["--t"])
        ends = [0.0] + guess + [t_guess]
        dur = [b - a for a, b in zip(ends, ends[1:])]
        r = arc_solve(f, z0, umax, target, sign, dur)
        if r is None:
            sys.exit("stage 2 did not converge")
        report(f"bang-bang, {len(guess)} switches (CVODES rtol 1e-12)", r)
        result["bang_bang"] = r
        # one line for scripts and tests: T, then the switch times (s), full precision
        print("BANG_BANG " + " ".join(repr(x) for x in [r["t_final"]] + r["switches"]))
    else:
        n = int(opts.get("--grid", "100"))
        grid_mode(f, z0, umax, target, t_rigid, n, int(opts.get("--starts", "7")), result)
    if "--json" in opts or "--json" in args:
        print("JSON " + json.dumps(result))


def grid_mode(f, z0, umax, target, t_rigid, n, starts, result):
    """Stage 1 from starting guesses that know nothing of flexmb's answer."""
    def pieces(first, fractions):
        def u0(s, t):
            k = sum(1 for fr in fractions if s > fr * t)
            return first * umax * (-1.0) ** k
        return u0

    guesses = [
        ("-+- at 0.15, 0.65 T", 0.8 * t_rigid, pieces(-1.0, [0.15, 0.65])),
        ("+- (1 switch at T/2)", t_rigid, pieces(1.0, [0.5])),
        ("-+ (1 switch at T/2)", t_rigid, pieces(-1.0, [0.5])),
        ("zero", t_rigid, lambda s, t: 0.0),
        ("+-+ at 0.35, 0.85 T", t_rigid, pieces(1.0, [0.35, 0.85])),
        ("-+-+ at 0.15, 0.6, 0.8 T", 0.8 * t_rigid, pieces(-1.0, [0.15, 0.6, 0.8])),
        ("-+-+- at 0.15, 0.6, 0.7, 0.8 T", 0.8 * t_rigid, pieces(-1.0, [0.15, 0.6, 0.7, 0.8])),
    ][:starts]
    runs = []
    for name, t0, u0 in guesses:
        r = grid_solve(f, z0, umax, target, n, t0, u0, t_rigid)
        if r is None:
            print(f"  grid ({n} intervals), start '{name}': IPOPT did not converge")
            continue
        t, u = r
        sign, sw = arcs_of(u, umax, t)
        inner = [(round((k + 0.5) * t / n, 3), round(v, 1)) for k, v in enumerate(u)
                 if abs(v) < 0.999 * umax]
        print(f"  grid ({n} intervals), start '{name}': T = {t:.6f} s, first sign {sign:+.0f}, "
              f"u jumps near {[round(x, 3) for x in sw]}; off the bounds (t, u): {inner}")
        runs.append({"start": name, "t_final": t, "sign": sign, "u": u})
    result["grid"] = runs


if __name__ == "__main__":
    main()
