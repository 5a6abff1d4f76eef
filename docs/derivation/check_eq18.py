#!/usr/bin/env python3
"""Machine check of docs/derivation.md (flexmb): full nonlinear substructure
equations (18), zero-order (30), first-order (35)-(36), hinge kinematics (42c)/(59).

Run:  python3 docs/derivation/check_eq18.py      (sympy only; ~1-2 min)

Independent reference ("direct"): the body is a set of point masses m_k at r_k with
3 x n mode matrices Phi_k.  T = 1/2 sum m_k |V + w x (r_k + Phi_k q) + Phi_k p|^2 is
built from the point velocities, the quasi-coordinate Lagrange equations are formed by
differentiating T (sympy), and generalized forces come from the actuators' power.
"Formula" side: derivation.md's mass matrix and right-hand side, evaluated ONLY from the
constant integrals m, S0, J0, Phibar, N_ab, P_ab (sums over the point masses).
Because both sides are linear in the mass distribution, check A (one point mass with
fully symbolic m, r, Phi, and symbolic state) proves the identity for any body.
"""
import random
import sympy as sp
from sympy import Matrix, Rational as Rat, zeros, eye

n = 2
random.seed(20240607)
FAIL = []


def report(name, ok, extra=""):
    print(f"[{'PASS' if ok else 'FAIL'}] {name}{(' -- ' + extra) if extra else ''}")
    if not ok:
        FAIL.append(name)


def skew(a):
    return Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def is_zero(M):
    return all(sp.expand(x) == 0 for x in M)


def rrat():
    return Rat(random.randint(-9, 9), random.randint(1, 4))


def rvec(k):
    return Matrix([rrat() for _ in range(k)])


def rmat(r, c):
    return Matrix(r, c, lambda i, j: rrat())


def cayley(a):
    """exact rational rotation matrix from a rational vector"""
    A = skew(a)
    return (eye(3) - A / 2) * (eye(3) + A / 2).inv()


def svec(name, k):
    return Matrix(sp.symbols(f"{name}0:{k}"))


E3 = [[[int(sp.LeviCivita(a, b, c)) for c in range(3)] for b in range(3)] for a in range(3)]


# ----------------------------------------------------------------------------------
# Formula side: everything from the constant integrals only
# ----------------------------------------------------------------------------------
class Body:
    def __init__(self, masses, points, Phis, K):
        self.m = sum(masses)
        self.S0 = sum((mk * rk for mk, rk in zip(masses, points)), zeros(3, 1))
        self.J0 = sum((mk * (rk.dot(rk) * eye(3) - rk * rk.T) for mk, rk in zip(masses, points)), zeros(3, 3))
        self.Pb = sum((mk * Pk for mk, Pk in zip(masses, Phis)), zeros(3, n))
        # N_ab = int rho phi_a phi_b^T (n x n),  P_ab = int rho r_a phi_b^T (1 x n)
        self.N = [[sum((mk * Pk[a, :].T * Pk[b, :] for mk, Pk in zip(masses, Phis)), zeros(n, n))
                   for b in range(3)] for a in range(3)]
        self.P = [[sum((mk * rk[a] * Pk[b, :] for mk, rk, Pk in zip(masses, points, Phis)), zeros(1, n))
                   for b in range(3)] for a in range(3)]
        self.K = K
        self.M = self.N[0][0] + self.N[1][1] + self.N[2][2]
        self.trP = self.P[0][0] + self.P[1][1] + self.P[2][2]
        # Phitilde_a = sum_bc eps_abc P_bc
        self.Pt = Matrix.vstack(*[sum((E3[a][b][c] * self.P[b][c] for b in range(3) for c in range(3)),
                                      zeros(1, n)) for a in range(3)])

    def S(self, q):
        return self.S0 + self.Pb * q

    def J1(self, q):
        return Matrix(3, 3, lambda a, b: (2 * self.trP * q)[0] * int(a == b) - ((self.P[a][b] + self.P[b][a]) * q)[0])

    def J2(self, q):
        qMq = (q.T * self.M * q)[0]
        return Matrix(3, 3, lambda a, b: qMq * int(a == b) - (q.T * self.N[a][b] * q)[0])

    def J(self, q):
        return self.J0 + self.J1(q) + self.J2(q)

    def Gam(self, q):  # int rho (Phi q)~ Phi, 3 x n
        return Matrix.vstack(*[sum((E3[a][b][c] * q.T * self.N[b][c] for b in range(3) for c in range(3)),
                                   zeros(1, n)) for a in range(3)])

    def Phihat(self, w):  # int rho r~ w~ Phi, 3 x n
        return Matrix.vstack(*[w[a] * self.trP - sum((w[c] * self.P[c][a] for c in range(3)), zeros(1, n))
                               for a in range(3)])

    def Lam(self, w, q):  # int rho (Phi q)~ w~ Phi, 3 x n
        return Matrix.vstack(*[w[a] * (q.T * self.M) - sum((w[c] * q.T * self.N[c][a] for c in range(3)), zeros(1, n))
                               for a in range(3)])

    def Ht(self, w):  # int rho Phi^T w~ Phi
        W = skew(w)
        return sum((W[a, b] * self.N[a][b] for a in range(3) for b in range(3)), zeros(n, n))

    def Hb(self, w):  # int rho Phi^T w~^2 Phi
        W = skew(w) ** 2
        return sum((W[a, b] * self.N[a][b] for a in range(3) for b in range(3)), zeros(n, n))

    def mass(self, q):
        St = skew(self.S(q))
        B = self.Pt + self.Gam(q)
        top = Matrix.hstack(self.m * eye(3), St.T, self.Pb)
        mid = Matrix.hstack(St, self.J(q), B)
        bot = Matrix.hstack(self.Pb.T, B.T, self.M)
        return Matrix.vstack(top, mid, bot)

    def rhs(self, V, w, q, p, F, Mo, Q):
        W = skew(w)
        rV = F - self.m * W * V - W * W * self.S(q) - 2 * W * self.Pb * p
        rW = Mo - skew(self.S(q)) * W * V - W * self.J(q) * w - 2 * (self.Phihat(w) + self.Lam(w, q)) * p
        rP = Q - self.K * q - self.Pb.T * W * V + self.Phihat(w).T * w - 2 * self.Ht(w) * p - self.Hb(w) * q
        return Matrix.vstack(rV, rW, rP)


def gen_forces(q, forces, torques):
    """eq. (28): forces = [(f, r_f, Phi(r_f))], torques = [(m_t, Psi(r_t))]"""
    F = zeros(3, 1); Mo = zeros(3, 1); Q = zeros(n, 1)
    for f, rf, Pf in forces:
        F += f; Mo += (rf + Pf * q).cross(f); Q += Pf.T * f
    for mt, Ps in torques:
        Mo += mt; Q += Ps.T * mt
    return F, Mo, Q


# ----------------------------------------------------------------------------------
# Direct side: T from point velocities, Lagrange equations in quasi-coordinates
# ----------------------------------------------------------------------------------
def T_direct(masses, points, Phis, V, w, q, p):
    T = 0
    for mk, rk, Pk in zip(masses, points, Phis):
        vel = V + w.cross(rk + Pk * q) + Pk * p
        T += mk * vel.dot(vel) / 2
    return sp.expand(T)


def power(V, w, q, p, forces, torques):
    P = 0
    for f, rf, Pf in forces:
        P += f.dot(V + w.cross(rf + Pf * q) + Pf * p)
    for mt, Ps in torques:
        P += mt.dot(w + Ps * p)
    return P


def direct_residual(T, K, V, w, q, p, Vd, wd, pd, forces, torques):
    nu = Matrix.vstack(V, w, p); nud = Matrix.vstack(Vd, wd, pd)
    Pn = Matrix([sp.diff(T, x) for x in nu])
    dPn = Pn.jacobian(nu) * nud + Pn.jacobian(q) * p
    Pv, Pw = Pn[0:3, 0], Pn[3:6, 0]
    dTdq = Matrix([sp.diff(T, x) for x in q])
    pw = power(V, w, q, p, forces, torques)
    G = Matrix([sp.diff(pw, x) for x in nu])  # generalized forces from virtual power
    Ev = dPn[0:3, 0] + skew(w) * Pv - G[0:3, 0]
    Ew = dPn[3:6, 0] + skew(V) * Pv + skew(w) * Pw - G[3:6, 0]
    Ep = dPn[6:, 0] - dTdq + K * q - G[6:, 0]
    return Matrix.vstack(Ev, Ew, Ep)


# state symbols
V, w, q, p = svec("V", 3), svec("w", 3), svec("q", n), svec("p", n)
Vd, wd, pd = svec("Vd", 3), svec("wd", 3), svec("pd", n)
nu = Matrix.vstack(V, w, p); nud = Matrix.vstack(Vd, wd, pd)

print("== 1. full nonlinear equations (18): mass matrix and right-hand side ==")
# --- check A: one point mass, everything symbolic (proves the identity for any body)
m0 = sp.Symbol("m0", positive=True)
r0 = svec("r", 3)
Ph0 = Matrix(3, n, sp.symbols(f"phi0:{3 * n}"))
k11, k12, k22 = sp.symbols("k11 k12 k22")
Ksym = Matrix([[k11, k12], [k12, k22]])
fA, rfA, PfA = svec("f", 3), svec("rf", 3), Matrix(3, n, sp.symbols(f"phif0:{3 * n}"))
mtA, PsA = svec("mt", 3), Matrix(3, n, sp.symbols(f"psi0:{3 * n}"))
forcesA, torquesA = [(fA, rfA, PfA)], [(mtA, PsA)]
bodyA = Body([m0], [r0], [Ph0], Ksym)
TA = T_direct([m0], [r0], [Ph0], V, w, q, p)
# T = 1/2 nu^T M(q) nu exactly
report("A0: T_direct == 1/2 nu^T M(q) nu (symbolic point mass)",
       sp.expand(TA - (nu.T * bodyA.mass(q) * nu)[0] / 2) == 0)
EA = direct_residual(TA, Ksym, V, w, q, p, Vd, wd, pd, forcesA, torquesA)
F, Mo, Q = gen_forces(q, forcesA, torquesA)
mine = bodyA.mass(q) * nud - bodyA.rhs(V, w, q, p, F, Mo, Q)
report("A1: M(q) nu_dot - rhs == direct Lagrange residual (symbolic m, r, Phi, K, force, torque, state)",
       is_zero(EA - mine))

# --- check B: K = 5 point masses, random rational data
Kp = 5
massesB = [Rat(random.randint(1, 9), random.randint(1, 3)) for _ in range(Kp)]
pointsB = [rvec(3) for _ in range(Kp)]
PhisB = [rmat(3, n) for _ in range(Kp)]
KB = rmat(n, n); KB = KB * KB.T + eye(n)
forcesB = [(svec("fB", 3), rvec(3), rmat(3, n))]
torquesB = [(svec("mB", 3), rmat(3, n))]
bodyB = Body(massesB, pointsB, PhisB, KB)
TB = T_direct(massesB, pointsB, PhisB, V, w, q, p)
EB = direct_residual(TB, KB, V, w, q, p, Vd, wd, pd, forcesB, torquesB)
F, Mo, Q = gen_forces(q, forcesB, torquesB)
mineB = bodyB.mass(q) * nud - bodyB.rhs(V, w, q, p, F, Mo, Q)
report("B1: same identity, K=5 rational point masses, symbolic state", is_zero(EB - mineB))
# floating-point comparison at random values
vals = {s: random.uniform(-2, 2) for s in list(V) + list(w) + list(q) + list(p) + list(nud)
        + list(forcesB[0][0]) + list(torquesB[0][0])}
a = Matrix(EB.subs(vals)).evalf(); b = Matrix(mineB.subs(vals)).evalf()
err = max(abs(x) for x in (a - b)) / max(abs(x) for x in a)
report("B2: random float state, relative difference", err < 1e-12, f"{float(err):.2e}")

print("== 2. energy and momentum ==")
KBs = bodyB.K
MB = bodyB.mass(q)
Mdot = sum((sp.diff(MB, qi) * pi for qi, pi in zip(q, p)), zeros(6 + n, 6 + n))
F0 = zeros(3, 1); Q0 = zeros(n, 1)
Edot = (nu.T * bodyB.rhs(V, w, q, p, F0, F0, Q0))[0] + (nu.T * Mdot * nu)[0] / 2 + (q.T * KBs * p)[0]
report("C1: d(T+V)/dt = nu^T rhs + 1/2 nu^T Mdot nu + q^T K p == 0 identically (F=M=Q=0)",
       sp.expand(Edot) == 0)
Edot_f = (nu.T * bodyB.rhs(V, w, q, p, F, Mo, Q))[0] + (nu.T * Mdot * nu)[0] / 2 + (q.T * KBs * p)[0]
report("C2: with actuators, d(T+V)/dt == actuator power sum f.v_i + m.(w + Psi p)",
       sp.expand(Edot_f - power(V, w, q, p, forcesB, torquesB)) == 0)
# numeric: solve for accelerations exactly, use the DIRECT T for energy and momenta
st = {s: rrat() for s in list(V) + list(w) + list(q) + list(p)}
acc = MB.subs(st).LUsolve(bodyB.rhs(V, w, q, p, F0, F0, Q0).subs(st))
accs = dict(zip(list(nud), list(acc)))
dT = sum(sp.diff(TB, x) * xd for x, xd in zip(nu, nud)) + sum(sp.diff(TB, x) * xd for x, xd in zip(q, p))
dE = (dT + (q.T * KBs * p)[0]).subs(st).subs(accs)
report("C3: exact rational state, solved accelerations, d(T_direct+V)/dt == 0", sp.simplify(dE) == 0, str(dE))
Pn = Matrix([sp.diff(TB, x) for x in nu])
dPn = (Pn.jacobian(nu) * nud + Pn.jacobian(q) * p)
lin = (dPn[0:3, 0] + skew(w) * Pn[0:3, 0]).subs(st).subs(accs)
ang = (dPn[3:6, 0] + skew(V) * Pn[0:3, 0] + skew(w) * Pn[3:6, 0]).subs(st).subs(accs)
report("C4: d/dt p_lin + w x p_lin == F (=0), p_lin = dT/dV", is_zero(lin))
report("C5: d/dt h + V x p_lin + w x h == M (=0), h = dT/dw", is_zero(ang))

# short time integration (RK4, floats): energy, inertial linear and angular momentum
fM = sp.lambdify([q], MB, "mpmath")
fR = sp.lambdify([V, w, q, p], bodyB.rhs(V, w, q, p, F0, F0, Q0), "mpmath")
fT = sp.lambdify([V, w, q, p], TB, "mpmath")
fP = sp.lambdify([V, w, q, p], Pn, "mpmath")
import mpmath as mp
mp.mp.dps = 30


def deriv(y):
    Vv, wv, qv, pv = y[0:3], y[3:6], y[6:6 + n], y[6 + n:6 + 2 * n]
    C = mp.matrix(3, 3)
    for i in range(9):
        C[i // 3, i % 3] = y[6 + 2 * n + i]
    acc = mp.lu_solve(fM(mp.matrix(qv)), fR(mp.matrix(Vv), mp.matrix(wv), mp.matrix(qv), mp.matrix(pv)))
    W = mp.matrix([[0, -wv[2], wv[1]], [wv[2], 0, -wv[0]], [-wv[1], wv[0], 0]])
    Cd = -W * C
    Rd = C.T * mp.matrix(Vv)
    return list(acc[0:6]) + list(pv) + list(acc[6:6 + n]) + [Cd[i // 3, i % 3] for i in range(9)] + list(Rd)


def invariants(y):
    Vv, wv, qv, pv = [mp.matrix(y[a:b]) for a, b in ((0, 3), (3, 6), (6, 6 + n), (6 + n, 6 + 2 * n))]
    C = mp.matrix(3, 3)
    for i in range(9):
        C[i // 3, i % 3] = y[6 + 2 * n + i]
    R = mp.matrix(y[15 + 2 * n:18 + 2 * n])
    E = fT(Vv, wv, qv, pv) + (qv.T * mp.matrix(KB.tolist()) * qv)[0] / 2
    Pn_ = fP(Vv, wv, qv, pv)
    plin = C.T * Pn_[0:3, 0]
    h = C.T * Pn_[3:6, 0]
    cross = mp.matrix([R[1] * plin[2] - R[2] * plin[1], R[2] * plin[0] - R[0] * plin[2], R[0] * plin[1] - R[1] * plin[0]])
    return E, plin, h + cross


y = [mp.mpf(random.uniform(-1, 1)) for _ in range(6 + 2 * n)] + [1, 0, 0, 0, 1, 0, 0, 0, 1] + [0, 0, 0]
E0, pl0, H0 = invariants(y)
dt, steps = mp.mpf("0.002"), 500
for _ in range(steps):
    k1 = deriv(y); k2 = deriv([a + dt / 2 * b for a, b in zip(y, k1)])
    k3 = deriv([a + dt / 2 * b for a, b in zip(y, k2)]); k4 = deriv([a + dt * b for a, b in zip(y, k3)])
    y = [a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
E1, pl1, H1 = invariants(y)
dE = abs(E1 - E0) / abs(E0); dpl = mp.norm(pl1 - pl0) / mp.norm(pl0); dH = mp.norm(H1 - H0) / mp.norm(H0)
report("C6: RK4, 1 s, dt=2 ms: relative drift of T+V, inertial momentum, inertial angular momentum about I",
       max(dE, dpl, dH) < 1e-8, f"{float(dE):.1e}, {float(dpl):.1e}, {float(dH):.1e}")

print("== 3. comparison with the paper's (18) as printed (symbols identified, omega_dot terms on the right) ==")
b = bodyA
W, Wd = skew(w), skew(wd)
F, Mo, Q = gen_forces(q, forcesA, torquesA)
S0t = skew(b.S0)
p18a = (b.m * Vd + S0t.T * wd + b.Pb * pd) - (-b.m * W * V - W * S0t.T * w - 2 * W * b.Pb * p - (Wd + W * W) * b.Pb * q + F)
p18b = (S0t * Vd + b.J0 * wd + b.Pt * pd) - (-S0t * W * V - W * b.J0 * w - 2 * b.Phihat(w) * p
                                            - (skew(skew(V) * w) * b.Pb - skew(Vd) * b.Pb + 2 * b.Phihat(wd) + 2 * W * b.Phihat(w)
                                               - (Wd + W * W) * b.Pt) * q + Mo)
p18c = (b.Pb.T * Vd + b.Pt.T * wd + b.M * pd) - (-b.Pb.T * W * V + b.Phihat(w).T * w - 2 * b.Ht(w) * p
                                                 - (b.K + b.Hb(w) + b.Ht(wd)) * q + Q)
report("D1: (18a) as printed == exact row (a)", is_zero(p18a - mine[0:3, 0]))
report("D2: (18c) as printed == exact row (c)", is_zero(p18c - mine[6:, 0]))
dropped = b.J2(q) * wd + b.Gam(q) * pd + W * b.J2(q) * w + 2 * b.Lam(w, q) * p
report("D3: exact row (b) - (18b) == J2(q) w_dot + Gam(q) p_dot + w~ J2(q) w + 2 Lam(w,q) p  (all O(q^2, qp))",
       is_zero(mine[3:6, 0] - p18b - dropped))
# the two-form identities used in the document
report("D4: J1(q) w == 2 Phihat(w) q - w~ Phitilde q", is_zero(b.J1(q) * w - 2 * b.Phihat(w) * q + W * b.Pt * q))
report("D5: Gam(q)^T w == Htilde(w) q ;  Phihat(w)^T w == -sum (w~^2)_ab P_ba^T",
       is_zero(b.Gam(q).T * w - b.Ht(w) * q)
       and is_zero(b.Phihat(w).T * w + sum(((W * W)[a_, c_] * b.P[c_][a_].T for a_ in range(3) for c_ in range(3)), zeros(n, 1))))

Jd2 = Matrix(3, 3, lambda a_, b_: 2 * int(a_ == b_) * (q.T * b.M * p)[0] - (q.T * (b.N[a_][b_] + b.N[b_][a_]) * p)[0])
report("D6: -2[Phihat(w) + Lam(w,q)] p == -(J1(p) + J2dot) w - w~ (Phitilde + Gam(q)) p,  J2dot = dJ2/dt",
       is_zero(-2 * (b.Phihat(w) + b.Lam(w, q)) * p + (b.J1(p) + Jd2) * w + W * (b.Pt + b.Gam(q)) * p)
       and is_zero(Jd2 - sum((sp.diff(b.J2(q), qi) * pi for qi, pi in zip(q, p)), zeros(3, 3))))

print("== 4. zero-order (30) and first-order (35)-(36) ==")
e = sp.Symbol("e")
V0, w0, V1, w1 = svec("V0_", 3), svec("w0_", 3), svec("V1_", 3), svec("w1_", 3)
Vd0, wd0, Vd1, wd1 = svec("Vd0_", 3), svec("wd0_", 3), svec("Vd1_", 3), svec("wd1_", 3)
f0, f1, mt0, mt1 = svec("f0_", 3), svec("f1_", 3), svec("m0_", 3), svec("m1_", 3)
sub = {}
for X, X0, X1 in ((V, V0, V1), (w, w0, w1), (Vd, Vd0, Vd1), (wd, wd0, wd1), (fA, f0, f1), (mtA, mt0, mt1)):
    sub.update({x: x0 + e * x1 for x, x0, x1 in zip(X, X0, X1)})
for X in (q, p, pd):
    sub.update({x: e * x for x in X})
Rfull = mine.subs(sub, simultaneous=True)
R0 = Rfull.subs(e, 0)
R1 = sp.diff(Rfull, e).subs(e, 0)
W0, Wd0 = skew(w0), skew(wd0)
Pf, Ps = PfA, PsA
z30a = b.m * Vd0 + S0t.T * wd0 - (-b.m * W0 * V0 + W0 * S0t * w0 + f0)
z30b = S0t * Vd0 + b.J0 * wd0 - (-S0t * W0 * V0 - W0 * b.J0 * w0 + skew(rfA) * f0 + mt0)
report("E1: q=p=0 limit of rows (a),(b) == (30a),(30b)", is_zero(R0[0:3, 0] - z30a) and is_zero(R0[3:6, 0] - z30b))
Gam_ = S0t * W0 - 2 * W0 * S0t - b.m * skew(V0)
Aleph = (Wd0 + W0 * W0) * b.Pb
Delta = 2 * W0 * b.J0 + b.J0 * W0 - b.J0.trace() * W0 - S0t * skew(V0)
Xi = (skew(skew(V0) * w0) - skew(Vd0)) * b.Pb + 2 * b.Phihat(wd0) + 2 * W0 * b.Phihat(w0) - (Wd0 + W0 * W0) * b.Pt
Ups = -b.Pt.T * W0 - 2 * b.Phihat(w0).T - b.Pb.T * skew(V0)
Khat = b.K + b.Hb(w0) + b.Ht(wd0)
delta = -b.Pb.T * (Vd0 + W0 * V0) - b.Pt.T * wd0 + b.Phihat(w0).T * w0 + Pf.T * f0 + Ps.T * mt0
r35a = b.m * Vd1 + S0t.T * wd1 + b.Pb * pd - (-b.m * W0 * V1 - Gam_ * w1 - 2 * W0 * b.Pb * p - Aleph * q + f1)
r35b = S0t * Vd1 + b.J0 * wd1 + b.Pt * pd - (-S0t * W0 * V1 - Delta * w1 - 2 * b.Phihat(w0) * p - Xi * q
                                             + skew(rfA) * f1 + mt1)
r35c = b.Pb.T * Vd1 + b.Pt.T * wd1 + b.M * pd - (-b.Pb.T * W0 * V1 - Ups * w1 - 2 * b.Ht(w0) * p - Khat * q
                                                 + Pf.T * f1 + Ps.T * mt1)
fterm = skew(f0) * Pf   # sum f~_i0 Phi(r_i)
report("E2: first-order row (a) == (35a) with Gamma_s as printed, aleph_s = (wd0~ + w0~^2) Phibar (WITHOUT the f~ Phi term)",
       is_zero(R1[0:3, 0] - r35a))
report("E3: printed aleph_s (with + sum f~_i0 Phi(r_i)) does NOT match (expected FAIL of the printed form)",
       not is_zero(R1[0:3, 0] - (r35a + fterm * q)))
report("E4: first-order row (b) == (35b) with Delta_s as printed and Xi_s + sum f~_i0 Phi(r_i)",
       is_zero(R1[3:6, 0] - (r35b + fterm * q)))
report("E5: first-order row (c) == (35c) with Upsilon_s, Khat_s as printed; zero-order row (c) == -delta_s1",
       is_zero(R1[6:, 0] - r35c) and is_zero(R0[6:, 0] + delta))

print("== 5. hinge kinematics with elastic offset, (42c), (59) ==")
th = sp.symbols("th1:4")


def C123(t1, t2, t3):  # eq. (80)
    c, s = sp.cos, sp.sin
    return Matrix([[c(t2) * c(t3), c(t1) * s(t3) + s(t1) * s(t2) * c(t3), s(t1) * s(t3) - c(t1) * s(t2) * c(t3)],
                   [-c(t2) * s(t3), c(t1) * c(t3) - s(t1) * s(t2) * s(t3), s(t1) * c(t3) + c(t1) * s(t2) * s(t3)],
                   [s(t2), -s(t1) * c(t2), c(t1) * c(t2)]])


def D123(t1, t2, t3):  # eq. (81)
    c, s = sp.cos, sp.sin
    return Matrix([[c(t2) * c(t3), s(t3), 0], [-c(t2) * s(t3), c(t3), 0], [s(t2), 0, 1]])


t = sp.Symbol("t")
t0 = Rat(3, 10)


def poly(k, deg=2):
    return Matrix([sum(rrat() * t ** j for j in range(deg + 1)) for _ in range(k)])


def at(X, order=0):
    return Matrix(sp.diff(X, t, order).subs(t, t0)).evalf(30)


def omega_of(C):  # C maps inertial -> body, Cdot = -w~ C
    Wm = at(-sp.diff(C, t) * C.T)
    return Matrix([Wm[2, 1], Wm[0, 2], Wm[1, 0]]), Wm


thp, thq = poly(3), poly(3)
Cp, Cq = C123(*thp), C123(*thq)
wp, Wm = omega_of(Cp)
report("F0: eq. (80)/(81): -Cdot C^T is skew and equals (D thetadot)~",
       max(abs(x) for x in (Wm + Wm.T)) < 1e-25 and max(abs(x) for x in (wp - at(D123(*thp)) * at(thp, 1))) < 1e-25)
wq, _ = omega_of(Cq)
Rp, qp = poly(3), poly(n)
L, PhiL = rvec(3), rmat(3, n)
Rq = Rp + Cp.T * (L + PhiL * qp)
Vp = at(Cp) * at(Rp, 1); Vq = at(Cq) * at(Rq, 1)
Cqp = at(Cq) * at(Cp).T
rho = L + PhiL * at(qp)
Vq_f = Cqp * (Vp - skew(rho) * wp + PhiL * at(qp, 1))
report("F1: V_q == C_qp [V_p - (L + Phi_pq q_p)~ w_p + Phi_pq p_p]", max(abs(x) for x in (Vq - Vq_f)) < 1e-25)
# acceleration (needed for Tdot in the synthesis)
Vp_t = Cp * sp.diff(Rp, t); Vq_t = Cq * sp.diff(Rq, t)
Vpd, Vqd = at(Vp_t, 1), at(Vq_t, 1)
wpd = at(D123(*thp) * sp.diff(thp, t), 1)
Wp = skew(wp)
Vqd_f = Cqp * (Vpd - skew(rho) * wpd + PhiL * at(qp, 2) + Wp * Vp + Wp * Wp * rho + 2 * Wp * PhiL * at(qp, 1)) - skew(wq) * Vq
report("F2: Vdot_q == C_qp[Vdot_p - rho~ wdot_p + Phi pdot_p + w_p~V_p + w_p~^2 rho + 2 w_p~ Phi p_p] - w_q~ V_q",
       max(abs(x) for x in (Vqd - Vqd_f)) < 1e-25)

# linearization. C_s = (I - e beta_s~) C_s0 (first order suffices for d/de at e=0)
Cp0, Cq0 = cayley(rvec(3)), cayley(rvec(3))
Cqp0 = Cq0 * Cp0.T
bp, bq = svec("bp", 3), svec("bq", 3)
Vp0, wp0, Vp1, wp1 = svec("Vp0_", 3), svec("wp0_", 3), svec("Vp1_", 3), svec("wp1_", 3)
qs, ps, Up1 = svec("qp", n), svec("pp", n), svec("Up1_", 3)
Psi = rmat(3, n)
Vq_e = ((eye(3) - e * skew(bq)) * Cq0) * ((eye(3) - e * skew(bp)) * Cp0).T * (
    (Vp0 + e * Vp1) - skew(L + e * PhiL * qs) * (wp0 + e * wp1) + e * PhiL * ps)
Vq0 = Cqp0 * (Vp0 - skew(L) * wp0)
report("F3: zero order == (42c)", is_zero(Vq_e.subs(e, 0) - Vq0))
Vq1 = sp.diff(Vq_e, e).subs(e, 0)
free = skew(Vq0) * bq - Cqp0 * skew(Vp0 - skew(L) * wp0) * bp + Cqp0 * (Vp1 - skew(L) * wp1 + skew(wp0) * PhiL * qs + PhiL * ps)
report("F4: V_q1 (free joint, own beta_q1) == V_q0~ beta_q1 - C_qp (V_p0 - L~w_p0)~ beta_p1 + C_qp[V_p1 - L~w_p1 + w_p0~ Phi q_p + Phi p_p]",
       is_zero(Vq1 - free))
tie = {x: y for x, y in zip(bq, Cqp0 * (bp + Psi * qs))}
Vq1_tied = Vq1.subs(tie, simultaneous=True)
tied = Cqp0 * (skew(Vp0 - skew(L) * wp0) * Psi * qs + Vp1 - skew(L) * wp1 + skew(wp0) * PhiL * qs + PhiL * ps)
report("F5: V_q1 (tied, beta_q1 = C_qp(beta_p1 + Psi q_p)) has NO beta_p1 term; == C_qp[(V_p0 - L~w_p0)~ Psi q_p + ...]",
       is_zero(Vq1_tied - tied))
printed59 = (skew(Vp0) * Cqp0 + Cqp0 * (skew(skew(L) * wp0) - skew(Vp0))) * bp + (skew(Vp0) * Cqp0 * Psi + Cqp0 * skew(wp0) * PhiL) * qs \
    + Cqp0 * (Vp1 - skew(L) * wp1 + PhiL * ps)
report("F6: printed (59) - tied result == (V_p0~ - V_q0~) C_qp (beta_p1 + Psi q_p), i.e. (59) is right with V~_p0 -> V~_q0",
       is_zero(printed59 - tied - (skew(Vp0) - skew(Vq0)) * Cqp0 * (bp + Psi * qs)))
diff59 = sp.expand(printed59 - tied)
report("F7: printed (59) as written (V~_p0) differs from the tied result (expected FAIL of the printed form)",
       not is_zero(diff59), "(nonzero for generic V_p0, L, w_p0)")
# U_q1 line of (59)
Rp0, Rp1 = svec("Rp0_", 3), Cp0.T * Up1
Rq_e = (Rp0 + e * Rp1) + ((eye(3) - e * skew(bp)) * Cp0).T * (L + e * PhiL * qs)
Uq1 = Cq0 * sp.diff(Rq_e, e).subs(e, 0)
report("F8: U_q1 == C_qp (U_p1 - L~ beta_p1 + Phi_pq q_p)   [(59) line 1, as printed]",
       is_zero(Uq1 - Cqp0 * (Up1 - skew(L) * bp + PhiL * qs)))
# omega_q1 for the tied joint, time-dependent zero order; (38b) gives w_s1 = beta_s1dot + w_s0~ beta_s1
bpt, qpt = poly(3), poly(n)
Cqp0t = Cq * Cp.T
bqt = Cqp0t * (bpt + Psi * qpt)
Cq_e = (eye(3) - e * skew(bqt)) * Cq
Wq_e = -sp.diff(Cq_e, t) * Cq_e.T
wq1 = Matrix([sp.diff(Wq_e[2, 1], e), sp.diff(Wq_e[0, 2], e), sp.diff(Wq_e[1, 0], e)]).subs(e, 0)
wq1 = at(wq1)
wp1_ = at(bpt, 1) + skew(wp) * at(bpt)
wq1_f = Cqp * (skew(wp) * Psi * at(qpt) + wp1_ + Psi * at(qpt, 1))
report("F9: w_q1 == C_qp (w_p0~ Psi q_p + w_p1 + Psi p_p)   [(59) last line, as printed]",
       max(abs(x) for x in (wq1 - wq1_f)) < 1e-25)

print()
print("ALL CHECKS PASSED" if not FAIL else f"FAILED: {FAIL}")
