"""flexmb-codegen: symbolic expansion of one scene's equations with CasADi SX.

Reads the scene description JSON written by the `flexmb-codegen` crate (sizes, tree, held
velocities, actuators and torquers, and the graphs the crate traced from the runtime's
formulation) on stdin; writes on stdout, as JSON, the instruction lists of the CasADi Functions

    eqs18_19_nonlinear(x, tau, force, params) -> (kin, mass, rhs)
    eqs18_19_params(numbers) -> (params)                                   (traced)
    eq57_zero_order(x, tau, force, params) -> (kin, mass, rhs)             (traced)
    eq57_zero_order_params(numbers) -> (params)                            (traced)
    eq87_velocity_sensors(p, params) -> (velocity)
    eq78_first_order_free_joint(x0, a0, x1, tau, force, params) -> (kin, mass, rhs)
    eqs59_78_first_order_paper(x0, a0, x1, tau, force, params) -> (kin, mass, rhs)
    eqs57_78_jacobian_<form>(x0, a0, x1, e1, tau, force, params0, params) -> (...)
    eqs18_19_jacobian(x, a, tau, force, params) -> (dkin, dres, dres_force)

where `kin` are the kinematic rows (19) (`R_dot_1, theta_dot, q_dot`, dim n_pos), `mass` the
lower triangle, packed by rows, of the projected mass matrix `sum T_s^T Mass_s T_s` of
eq. (18) restricted to the free (not locked) velocities, and `rhs` the projected right-hand side
`sum T_s^T (rhs_s + loads_s - Mass_s a_s)` on the same velocities (eqs. 18, 25-28). `force` are
the actuator force amplitudes (N, one per actuator): the control law runs in the runtime
(`control::ActuatorLaw`) on what `eq87_velocity_sensors` measures, the collocated elastic velocity
`d_i^T Phi_i p` of each actuator from the elastic rates `p` (the tail of every state layout).

No physics here. The generator ran the runtime's formulation on its symbolic scalar, with the
model's numbers as inputs: `Equations0::system` (the zero order, eq. 57, on the state
`[R_1, theta_1..theta_N, V_1, omega_1..omega_N]` (45a)) and, in one trace,
`Nonlinear::system_at_loads` (18)-(19), the sensors (87), the tied form's constraint (59)
(`first_order::tied::tied_to_free`) and the change of variables (38) between the first-order
and the nonlinear coordinates (`first_order::coordinates`). `traced_function` rebuilds each
graph in CasADi; the functions above are those graphs, or CasADi's derivatives of them: the
Jacobians, and the first-order systems (78) as the linearization of the traced residual about
the zero-order motion along the traced change of variables (the free-joint form) and its
Galerkin projection on the traced constraint (59) (the paper's form). What is written here is
that algebra of derivatives and projections, and which entries each function holds. Each
family's `params` (`eq57_zero_order_params`, `eqs18_19_params`) is what its graph computes from
the numbers alone, computed once per model, so that a model of the same structure runs the same
code with its numbers.

Scene-specific pruning: the state entries the scene holds at zero (locked velocities; for a
planar scene also the out-of-plane positions `R_z`, `theta_1`, `theta_2`) are replaced by the
constant 0 before the expansion, so the generated code neither reads them nor computes with
them; a number of the model that is exactly zero is the constant 0 of the traced graph; CasADi's
SX simplification removes the structural zeros that follow, and `casadi.cse` merges common terms.
"""
import json
import sys

import casadi as ca

OPS = {
    ca.OP_ASSIGN: "assign", ca.OP_ADD: "add", ca.OP_SUB: "sub", ca.OP_MUL: "mul",
    ca.OP_DIV: "div", ca.OP_NEG: "neg", ca.OP_SQ: "sq", ca.OP_TWICE: "twice",
    ca.OP_SQRT: "sqrt", ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan",
    ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow",
    ca.OP_FABS: "abs", ca.OP_INV: "inv", ca.OP_FMIN: "min", ca.OP_FMAX: "max",
    ca.OP_CONST: "const", ca.OP_INPUT: "input", ca.OP_OUTPUT: "output",
}


def held_at_zero(x_in, zeroed):
    """`x_in` with the entries `zeroed` replaced by the constant 0 (the scene holds them there)."""
    zeroed = set(zeroed)
    return ca.vertcat(*[ca.SX(0.0) if i in zeroed else x_in[i] for i in range(x_in.shape[0])])


def tau_symbol(scene):
    """The time-given inputs `tau`: the torquers' torques (N m) and, with a prescribed root
    rotation (`[[prescribed]]`), its angular acceleration (rad/s^2) last."""
    return ca.SX.sym("tau", len(scene["torquers"]) + (1 if scene.get("prescribed") else 0))


def with_prescribed(scene, a_mat, b_vec, tau, key):
    """The projected right-hand side with the prescribed root acceleration (the last `tau`) as a
    known input: `b - A[:, i] a_i` for the held velocity `i` (`spin::hold` on the generic path);
    the caller drops row and column `i` with the other held velocities."""
    pr = scene.get("prescribed")
    if not pr:
        return b_vec
    i = pr[key]
    return b_vec - a_mat[:, i] * tau[tau.shape[0] - 1]


def traced_function(t):
    """The CasADi Function of a function the generator traced from the runtime's formulation
    (`flexmb-codegen`'s `traced.rs`): the graph `t["graph"]` (nodes `[id, op, operands...]`,
    operands first; an input node is `[id, "input", slot, index]`) rebuilt on SX symbols for
    the inputs `t["inputs"]` of sizes `t["sizes"]`, its outputs `t["outputs"]` after CSE.
    No physics here: the equations are the runtime's."""
    ins = [ca.SX.sym(n, k) for n, k in zip(t["inputs"], t["sizes"])]
    val = {}
    unary = {"neg": lambda a: -a, "sin": ca.sin, "cos": ca.cos, "sqrt": ca.sqrt}
    binary = {"add": lambda a, b: a + b, "sub": lambda a, b: a - b,
              "mul": lambda a, b: a * b, "div": lambda a, b: a / b}
    for node in t["graph"]["ops"]:
        i, op = node[0], node[1]
        if op == "const":
            val[i] = ca.SX(node[2])
        elif op == "input":
            val[i] = ins[node[2]][node[3]]
        elif op in unary:
            val[i] = unary[op](val[node[2]])
        elif op in binary:
            val[i] = binary[op](val[node[2]], val[node[3]])
        else:
            raise SystemExit(f"expand.py: traced operation `{op}` is not known")
    outs = [ca.vertcat(*[val[k] for k in o]) if o else ca.SX.zeros(0, 1)
            for o in t["graph"]["outputs"]]
    outs = ca.cse([ca.sparsify(o) for o in outs])
    return ca.Function(t["name"], ins, outs, t["inputs"], t["outputs"])


def expand(scene):
    n_b = scene["n_bodies"]
    np_ = 3 + 3 * n_b + sum(scene["n_q"])
    x_in = ca.SX.sym("x", 2 * np_)
    x = held_at_zero(x_in, scene["zeroed"]["nonlinear"])
    tau = tau_symbol(scene)
    force = ca.SX.sym("force", len(scene["actuators"]))
    kin, a_mat, b_vec = nonlinear_parts(scene, x, tau, force=force)
    b_vec = with_prescribed(scene, a_mat, b_vec, tau, "nonlinear")
    return packed_function("eqs18_19_nonlinear", x_in, tau, force, kin, a_mat, b_vec,
                           scene["locked"], params=params_symbol(scene))


def expand_sensors(scene):
    """The collocated velocity sensors of eq. (87) from the elastic rates `p` of all bodies (the
    tail of the nonlinear state and of both first-order states): the runtime's
    `Nonlinear::velocity_sensors_of`, traced (`velocity`, at a state whose other entries are 0)."""
    p = ca.SX.sym("p", sum(scene["n_q"]))
    n_x = traced_nonlinear(scene).size1_in(0)
    x = ca.vertcat(ca.SX.zeros(n_x - p.shape[0], 1), p)
    y = traced_outputs(scene, x=x)["velocity"]
    out = ca.cse(ca.sparsify(y))
    return ca.Function("eq87_velocity_sensors", [p, params_symbol(scene)], [out],
                       ["p", "params"], ["velocity"])


_TRACED = {}


def traced_nonlinear(scene):
    """The traced nonlinear formulation (`scene["traced"]["nonlinear"]`) as a CasADi Function,
    `(x, tau, force, params, x0, xt) -> (kin, a, b, velocity, free)`, rebuilt once."""
    if "nonlinear" not in _TRACED:
        _TRACED["nonlinear"] = traced_function(scene["traced"]["nonlinear"])
    return _TRACED["nonlinear"]


def zero_order_function(scene):
    """The traced zero order (`scene["traced"]["zero"]`) as a CasADi Function, rebuilt once."""
    if "zero" not in _TRACED:
        _TRACED["zero"] = traced_function(scene["traced"]["zero"])
    return _TRACED["zero"]


def params_symbol(scene):
    """The symbol `params` every function built on the nonlinear formulation takes: what
    `eqs18_19_params` computes from the model's numbers (`flexmb_runtime::generated::numbers::
    nonlinear`), so that a model of the same structure runs the same code with its numbers."""
    if "params" not in _TRACED:
        _TRACED["params"] = ca.SX.sym("params", traced_nonlinear(scene).size1_in(3))
    return _TRACED["params"]


def traced_outputs(scene, x=None, tau=None, force=None, x0=None, xt=None, xi=None, rate=None):
    """The traced formulation's outputs by name at the given expressions (the others 0), the
    model's numbers the symbol `params`."""
    f = traced_nonlinear(scene)
    given = [x, tau, force, params_symbol(scene), x0, xt, xi, rate]
    ins = [ca.SX.zeros(f.size1_in(k), 1) if v is None else v for k, v in enumerate(given)]
    return dict(zip(f.name_out(), f.call(ins)))


def nonlinear_parts(scene, x, tau, force):
    """The kinematic rows (19) (a list), the projected mass matrix `sum T_s^T Mass_s T_s` and
    the projected right-hand side `sum T_s^T (rhs_s + loads_s - Mass_s a_s)` of eq. (18) on
    every velocity at the nonlinear state `x` (an expression, its held entries already 0), the
    torquers' torques the first `tau`, the actuators applying `force` (their amplitudes, N; the
    control law runs in the runtime): the runtime's `Nonlinear::system_at_loads`, traced by the
    generator (`scene["traced"]["nonlinear"]`), called on these expressions so that CasADi
    simplifies what the held zeros remove."""
    n_t = len(scene["torquers"])
    out = traced_outputs(scene, x=x, tau=tau[0:n_t], force=force)
    kin, a, b = out["kin"], out["a"], out["b"]
    np_ = kin.shape[0]
    # `a` is row-major; reshape reads column-major, so it gives the transpose.
    return ca.vertsplit(kin), ca.reshape(a, np_, np_).T, b


def packed_function(name, x_in, tau, force, kin, a_mat, b_vec, locked, extra=(), params=None):
    """The kinematic rows, the packed lower triangle of the projected mass matrix and the
    projected right-hand side over the velocities that are not held, as one CasADi Function
    (one function so that both share the trigonometry and kinematics), after CSE. `extra`:
    (name, symbol) inputs between `x` and `tau` (the first-order functions' `a0`, `x1`)."""
    held = set(locked)
    free = [i for i in range(a_mat.shape[0]) if i not in held]
    tri = [a_mat[free[i], free[j]] for i in range(len(free)) for j in range(i + 1)]
    rhs = [b_vec[i] for i in free]
    outs = [ca.vertcat(*kin), ca.vertcat(*tri), ca.vertcat(*rhs)]
    outs = ca.cse([ca.sparsify(o) for o in outs])
    ins = [x_in] + [e[1] for e in extra] + [tau, force]
    names = ["x"] + [e[0] for e in extra] + ["tau", "force"]
    if params is not None:
        ins.append(params)
        names.append("params")
    fun = ca.Function(name, ins, outs, names, ["kin", "mass", "rhs"])
    return fun, free


def linearized_residual(scene, tau, n_act):
    """The nonlinear residual `R(y, a, u) = M(y) a - F(y, u)` of eq. (18) (the projected system on
    all velocities) with the actuator forces `u`, its kinematic rows `k(y)` (19) and their forward
    directional derivatives along `dy`, as one Function
    `(y, a, dy, tau, u, du) -> (k, M, R + dR, dk, B du)`, `B = dR/du`: at the zero-order motion
    the caller sets `u = 0` (the forces are first order) and `du` = the first-order forces."""
    n_b = scene["n_bodies"]
    np_ = 3 + 3 * n_b + sum(scene["n_q"])
    np0 = 3 + 3 * n_b
    y = ca.SX.sym("y", 2 * np_)
    acc = ca.SX.sym("a", np_)
    dy = ca.SX.sym("dy", 2 * np_)
    # NOTE: held where the zero-order state is held (a fixed root's velocities, a planar
    # scene's out-of-plane entries; a prescribed rate is read, not held), as on the generic
    # path; the nonlinear model's locked rows and first-order velocities are dropped by the
    # caller.
    held = [i if i < np0 else np_ + i - np0 for i in scene["zeroed"]["zero"]]
    u = ca.SX.sym("u", n_act)
    du = ca.SX.sym("du", n_act)
    kin, m, b = nonlinear_parts(scene, held_at_zero(y, held), tau, force=u)
    kin = ca.vertcat(*kin)
    res = ca.mtimes(m, acc) - b
    b_du = ca.jtimes(res, u, du) if n_act > 0 else ca.SX.zeros(res.shape[0], 1)
    params = params_symbol(scene)
    return ca.Function("lin", [y, acc, dy, tau, u, du, params],
                       [kin, m, res + ca.jtimes(res, y, dy), ca.jtimes(kin, y, dy), b_du])


def first_order_free(scene, x0, x0_in, a0, x1, tau, force):
    """The free-joint first-order system at the zero-order state `x0` (accelerations `a0`) for
    the perturbation `x1 = [U_11, beta_s, q, V_11, w_s, p]` (the nonlinear layout) and the
    actuator forces `force` (first order: `x1' = A x1 + B u + d`): the linearization of the
    nonlinear model about the zero-order trajectory (see first_order/synthesis.rs),
    `(kin1, M0, -(R0 + dR + B u))` with `M0 eta_dot = -(R0 + dR + B u)`. The change of
    variables (38) between `x1` and the nonlinear perturbation `dy` is the runtime's
    (`first_order::coordinates`), traced."""
    n_b = scene["n_bodies"]
    nqt = sum(scene["n_q"])
    np0 = 3 + 3 * n_b
    np_ = np0 + nqt
    z = ca.SX.zeros(nqt, 1)
    y0 = ca.vertcat(x0[0:np0], z, x0[np0:], z)
    acc0 = ca.vertcat(a0, z)
    # dy = S x1: the positions through (38), the velocities unchanged.
    xi = x1[0:np_]
    dpos = traced_outputs(scene, x0=x0, xi=xi)["positions"]
    dy = ca.vertcat(dpos, x1[np_:])
    n_act = len(scene["actuators"])
    kin0, m0, res, dkin, b_u = linearized_residual(scene, tau, n_act)(
        y0, acc0, dy, tau, ca.SX.zeros(n_act, 1), force, params_symbol(scene))
    res = res + b_u
    # xi_dot = S^-1 (dy_pos_dot - S_dot xi), S_dot along the zero-order motion x0_dot.
    x0_dot = ca.vertcat(kin0[0:np0], a0)
    rate = ca.vertcat(dkin[0:np0] - ca.jtimes(dpos[0:np0], x0_in, x0_dot), dkin[np0:np_])
    kin1 = traced_outputs(scene, x0=x0, rate=rate)["rates"]
    return kin1, m0, -res


def expand_first_order(scene, form):
    """The first-order system (eq. 78) of the perturbed solution, in the free-joint form or the
    paper's (59): inputs the zero-order state `x0`, its velocity rates `a0` (from eq. 57), the
    first-order state `x1`, the torques and the actuator forces; outputs as the other functions."""
    n_b = scene["n_bodies"]
    nqt = sum(scene["n_q"])
    np0 = 3 + 3 * n_b
    np_ = np0 + nqt
    x0_in = ca.SX.sym("x0", 2 * np0)
    x0 = held_at_zero(x0_in, scene["zeroed"]["zero"])
    a0_in = ca.SX.sym("a0", np0)
    a0 = held_at_zero(a0_in, [i for i in scene["locked_zero"] if i != prescribed_zero(scene)])
    tau = tau_symbol(scene)
    force = ca.SX.sym("force", len(scene["actuators"]))
    if form == "free_joint":
        x1_in = ca.SX.sym("x1", 2 * np_)
        # A prescribed rate has no first-order perturbation (held, like the root's others).
        pr = scene.get("prescribed")
        x1 = held_at_zero(x1_in, scene["zeroed"]["nonlinear"] + ([np_ + pr["nonlinear"]] if pr else []))
        kin1, m0, rhs = first_order_free(scene, x0, x0_in, a0, x1, tau, force)
        return packed_function("eq78_first_order_free_joint", x0_in, tau, force,
                               ca.vertsplit(kin1), m0, rhs,
                               scene["locked"], [("a0", a0_in), ("x1", x1_in)],
                               params=params_symbol(scene))
    # The paper's form: x_free = Pi(x0) x_tied by the constraint (59), eqs. (59)-(68).
    npt = 6 + nqt
    # The root's held first-order velocities (a fixed or prescribed root; a planar scene's
    # out-of-plane ones) and a planar scene's out-of-plane positions.
    held_t = [npt + i for i in scene["locked"] if i < 6]
    if scene["planar"]:
        held_t = [2, 3, 4] + held_t
    xt_in = ca.SX.sym("x1", 2 * npt)
    xt = held_at_zero(xt_in, held_t)
    # x_free = Pi(x0) x_tied, eq. (59): the runtime's `first_order::tied::tied_to_free`, traced.
    free = ca.vertsplit(traced_outputs(scene, x0=x0, xt=xt)["free"])
    xi_f, eta_f = ca.vertcat(*free[0:np_]), ca.vertcat(*free[np_:])
    kin_f, m0, rhs_f = first_order_free(scene, x0, x0_in, a0, ca.vertcat(xi_f, eta_f), tau,
                                        force)
    # (59) is consistent with (38), so the tied coordinates' own kinematic rows are exact.
    rows = list(range(6)) + list(range(np0, np_))
    xi_t_dot = ca.vertcat(*[kin_f[i] for i in rows])
    # eta_f_dot = P22 eta_t_dot + (P21 xi_t_dot + P21_dot xi_t + P22_dot eta_t), the latter known.
    known = ca.jtimes(eta_f, ca.vertcat(x0_in, xt_in),
                      ca.vertcat(x0_in_dot(scene, x0, a0), xi_t_dot, ca.SX.zeros(npt, 1)))
    p22 = ca.jacobian(eta_f, xt_in)[:, npt:]
    rhs_f = rhs_f - ca.mtimes(m0, known)
    # Dynamic rows projected with P22 (eqs. 77-79) on the free velocities of both forms.
    locked = set(scene["locked"])
    free_f = [i for i in range(np_) if i not in locked]
    p22f = p22[free_f, :]
    m_t = ca.mtimes(p22f.T, ca.mtimes(m0[free_f, free_f], p22f))
    rhs_t = ca.mtimes(p22f.T, rhs_f[free_f])
    held_v = [i - npt for i in held_t if i >= npt]
    return packed_function("eqs59_78_first_order_paper", x0_in, tau, force,
                           ca.vertsplit(xi_t_dot), m_t, rhs_t,
                           held_v, [("a0", a0_in), ("x1", xt_in)],
                           params=params_symbol(scene))


def prescribed_zero(scene):
    """The zero-order velocity a prescribed root rotation drives (None without one): its rate
    `a0` is the known acceleration, not 0."""
    pr = scene.get("prescribed")
    return pr["zero"] if pr else None


def x0_in_dot(scene, x0, a0):
    """The zero-order state's rate `[R_dot_1, theta_dot_s, a0]`: the kinematic rows (31) of the
    traced zero order (which read no number of the model), then `a0`."""
    zero = zero_order_function(scene)
    kin0 = zero(x0, ca.SX.zeros(zero.size1_in(1), 1), ca.SX.zeros(0, 1),
                ca.SX.zeros(zero.size1_in(3), 1))[0]
    return ca.vertcat(kin0, a0)


def expand_jacobian(scene):
    """The Jacobian of the nonlinear state equation from the residual `R = M a - F` of eq. (18)
    at the actuator forces `force` (inputs, as in `eqs18_19_nonlinear`): `dk/dx` of the
    kinematic rows (19), row-major (N_POS x N_X), `dR/dx` at the accelerations `a` on the free
    velocities, column-major (N_FREE x N_X), and `dR/du` with respect to the forces, row-major
    (N_FREE x N_ACT), so that the dynamic rows are `-M^-1 (dR/dx + dR/du du/dx)` at
    `a = M^-1 F` (the caller solves with the factor it already has; `du/dx` is the control
    law's, through the generated sensors: every law, as the perturbed Jacobian)."""
    n_b = scene["n_bodies"]
    np_ = 3 + 3 * n_b + sum(scene["n_q"])
    x_in = ca.SX.sym("x", 2 * np_)
    x = held_at_zero(x_in, scene["zeroed"]["nonlinear"])
    acc_in = ca.SX.sym("a", np_)
    # The prescribed velocity's acceleration is known, not zero: it stays in `a`.
    pr = scene.get("prescribed")
    acc = held_at_zero(acc_in, [i for i in scene["locked"] if not pr or i != pr["nonlinear"]])
    tau = tau_symbol(scene)
    force = ca.SX.sym("force", len(scene["actuators"]))
    kin, m, b = nonlinear_parts(scene, x, tau, force=force)
    held = set(scene["locked"])
    free = [i for i in range(np_) if i not in held]
    res = (ca.mtimes(m, acc) - b)[free]
    dk = ca.jacobian(ca.vertcat(*kin), x_in)
    dr = ca.jacobian(res, x_in)
    dk = ca.vertcat(*[dk[i, j] for i in range(np_) for j in range(2 * np_)])
    dr = ca.vertcat(*[dr[i, j] for j in range(2 * np_) for i in range(len(free))])
    du = row_major(ca.jacobian(res, force))
    outs = ca.cse([ca.sparsify(dk), ca.sparsify(dr), ca.sparsify(du)])
    return ca.Function("eqs18_19_jacobian", [x_in, acc_in, tau, force, params_symbol(scene)],
                       outs, ["x", "a", "tau", "force", "params"],
                       ["dkin", "dres", "dres_force"])


def unpacked(tri, n):
    """The symmetric `n x n` matrix of a lower triangle packed by rows."""
    m = ca.SX.zeros(n, n)
    k = 0
    for i in range(n):
        for j in range(i + 1):
            m[i, j] = tri[k]
            m[j, i] = tri[k]
            k += 1
    return m


def row_major(j):
    return ca.vertcat(*[j[r, c] for r in range(j.shape[0]) for c in range(j.shape[1])])


def col_major(j):
    return ca.vertcat(*[j[r, c] for c in range(j.shape[1]) for r in range(j.shape[0])])


def expand_perturbed_jacobian(scene, zero, free_zero, fo, form, limit):
    """The Jacobian of the generated perturbed rhs (eqs. 57 and 78, `form`) in the structured
    form of `eqs18_19_jacobian`: from the residuals `R0 = M0(x0) a0 - b0(x0)` of eq. (57) and
    `R1 = M1(x0) e1 - r1(x0, a0, x1, u)` of eq. (78) on their free velocities, at the rates
    `a0`, `e1` the right-hand side found, the partial derivatives the runtime chains
    (`da0/dx0 = -M0^-1 dR0/dx0`, then `de1/dx = -M1^-1 (dR1/dx + dR1/da0 da0/dx +
    dR1/du du/dx1)`, `flexmb_runtime::generated::perturbed`), row-major but `dres1`:
    `dkin0` (N0_POS x N0_X), `dres0` (N0_FREE x N0_X), `dkin1` (N1_POS x (N0_X + N1_X)),
    `dkin1_a0` (N1_POS x N0_POS), `dres1` (N1_FREE x (N0_X + N1_X), column-major), `dres1_a0` (N1_FREE x N0_POS), `dres1_force`
    (N1_FREE x N_ACT). `zero`, `fo`: the generated Functions, called on symbols (their
    expressions are inlined); `free_zero`: the zero-order free velocities. Its inputs end with
    the zero order's `params0` and the nonlinear formulation's `params`.

    Returns `(the Function, its instructions)`; the Function is None over `limit` (hub_arm_3d:
    67 932 and 84 456 instructions; the perturbed solution's implicit integrators then form the
    Jacobian by finite differences of the generated right-hand side), so that a scene whose
    Jacobian alone would be most of its module is not made to compile it."""
    x0 = ca.SX.sym("x0", zero.size1_in(0))
    tau = ca.SX.sym("tau", zero.size1_in(1))
    a0 = ca.SX.sym("a0", fo.size1_in(1))
    x1 = ca.SX.sym("x1", fo.size1_in(2))
    force = ca.SX.sym("force", fo.size1_in(4))
    nf0 = zero.size1_out(2)
    nf1 = fo.size1_out(2)
    e1 = ca.SX.sym("e1", nf1)
    params0 = ca.SX.sym("params0", zero.size1_in(3))
    params = params_symbol(scene)
    kin0, m0, b0 = zero(x0, tau, ca.SX.zeros(0, 1), params0)
    kin1, m1, b1 = fo(x0, a0, x1, tau, force, params)
    # The free zero-order velocities `free_zero`: the entries of a0 the zero-order solve returns.
    a0f = ca.vertcat(*[a0[i] for i in free_zero]) if nf0 else ca.SX.zeros(0, 1)
    r0 = ca.mtimes(unpacked(m0, nf0), a0f) - b0
    r1 = ca.mtimes(unpacked(m1, nf1), e1) - b1
    xx = ca.vertcat(x0, x1)
    ins = [x0, a0, x1, e1, tau, force, params0, params]
    in_names = ["x0", "a0", "x1", "e1", "tau", "force", "params0", "params"]
    name = f"eqs57_78_jacobian_{form}"
    outs = [("dkin0", row_major(ca.jacobian(kin0, x0))), ("dres0", row_major(ca.jacobian(r0, x0))),
            ("dkin1", row_major(ca.jacobian(kin1, xx))), ("dkin1_a0", row_major(ca.jacobian(kin1, a0))),
            ("dres1", col_major(ca.jacobian(r1, xx))),
            ("dres1_a0", row_major(ca.jacobian(r1, a0))),
            ("dres1_force", row_major(ca.jacobian(r1, force)))]
    exprs = ca.cse([ca.sparsify(o[1]) for o in outs])
    whole = ca.Function(name, ins, exprs, in_names, [o[0] for o in outs])
    n = whole.n_instructions()
    return (whole if n <= limit else None), n


def instructions(f):
    ops = []
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op not in OPS:
            raise SystemExit(f"expand.py: CasADi operation {op} is not supported by flexmb-codegen")
        name = OPS[op]
        ins, outs = list(f.instruction_input(k)), list(f.instruction_output(k))
        if name == "const":
            ops.append([name, outs[0], f.instruction_constant(k)])
        elif name == "input":
            ops.append([name, outs[0], ins[0], ins[1]])
        elif name == "output":
            ops.append([name, ins[0], outs[0], outs[1]])
        else:
            ops.append([name, outs[0]] + ins)
    return {
        "name": f.name(),
        "inputs": [{"name": f.name_in(i), "size": f.size1_in(i)} for i in range(f.n_in())],
        "outputs": [{"name": f.name_out(i), "size": f.size1_out(i),
                     "rows": list(f.sparsity_out(i).row())} for i in range(f.n_out())],
        "n_instructions": f.n_instructions(),
        "ops": ops,
    }


JACOBIAN_LIMIT = 60000
FIRST_ORDER_LIMIT = 40000
PERTURBED_JACOBIAN_LIMIT = 40000


def main():
    scene = json.load(sys.stdin)
    fun, free = expand(scene)
    traced_zero = scene["traced"]["zero"]
    zero, free_zero = zero_order_function(scene), traced_zero["free"]
    zero_params = traced_function(traced_zero["prepare"])
    nonlinear_params = traced_function(scene["traced"]["nonlinear"]["prepare"])
    fo_free, free_fo = expand_first_order(scene, "free_joint")
    fo_paper, free_paper = expand_first_order(scene, "paper")
    jac = expand_jacobian(scene)
    # NOTE: a large scene's Jacobian grows with the square of its size (a chain of 10 beams with
    # 5 functions each: 577 583 instructions); past JACOBIAN_LIMIT it is left out (the implicit
    # integrators then form it by finite differences) so that the build stays short.
    # The same for the first-order functions (the same chain: 51 228 and 70 945 operations, whose
    # compilation took most of an 8.7 min build): such a scene has no generated perturbed solution.
    funs = [fun, nonlinear_params, zero, zero_params]
    # Functions over their limit: (name, operations), named in the module's header.
    left_out = []
    if scene["actuators"]:
        funs.append(expand_sensors(scene))
    if max(fo_free.n_instructions(), fo_paper.n_instructions()) <= FIRST_ORDER_LIMIT:
        funs += [fo_free, fo_paper]
        # The perturbed solution's Jacobian (each form), left out over its limit (the runtime
        # then forms it by finite differences).
        for fo, form in [(fo_free, "free_joint"), (fo_paper, "paper")]:
            pj, n = expand_perturbed_jacobian(scene, zero, free_zero, fo, form,
                                              PERTURBED_JACOBIAN_LIMIT)
            if pj is None:
                left_out.append([f"eqs57_78_jacobian_{form}", n])
            else:
                funs.append(pj)
    else:
        left_out += [[f.name(), f.n_instructions()] for f in (fo_free, fo_paper)]
    if jac.n_instructions() <= JACOBIAN_LIMIT:
        funs.append(jac)
    else:
        left_out.append([jac.name(), jac.n_instructions()])
    json.dump({"casadi": ca.__version__,
               "free": {"nonlinear": free, "zero": free_zero, "first_order_free_joint": free_fo,
                        "first_order_paper": free_paper},
               "functions": [instructions(f) for f in funs],
               "left_out": left_out},
              sys.stdout)


if __name__ == "__main__":
    main()
