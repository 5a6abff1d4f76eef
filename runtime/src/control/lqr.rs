//! Time-varying LQR on the first-order system (78) with disturbance accommodation.
//!
//! Along the zero-order trajectory the open-loop first-order system is
//! `x1' = A(t) x1 + B(t) u + d(t)` (`first_order::synthesis::OpenLoop`; `B` from the actuator
//! rows, eqs. 28 and 39; `d` the persistent disturbance of the maneuver). The law minimizes
//!
//! ```text
//! J = x1(T)^T Q x1(T) + int_0^T (x1^T Q x1 + u^T R u) dt
//! ```
//!
//! with `R = r I` and `Q` either diagonal on the elastic coordinates only (`q_elastic` on every
//! `q`, `q_rate` on every `p`) or, with `weights = "energy"`, on the frame-independent energies:
//! `x1^T Q x1 = 2 q_elastic U + 2 q_rate T` ([`strain_matrix`], [`kinetic_matrix`]). With `tail`
//! the backward integration starts that long after the horizon. Its solution is `u = -R^-1 B^T (P x1 + s)`, `K = R^-1 B^T P`, with
//! the Riccati equation and the adjoint (feedforward) equation integrated backward from `T`:
//!
//! ```text
//! -P' = A^T P + P A - P B R^-1 B^T P + Q,      P(T) = Q
//! -s' = (A - B K)^T s + P d,                   s(T) = 0,     u_ff = -R^-1 B^T s
//! ```
//!
//! Why not a steady CARE on the whole state: internal actuator forces conserve the linear and
//! angular momentum, so the rigid-body perturbations (`U_11`, `V_11` and the combination of
//! `beta_11` and `q` that the angular momentum integrates) are not controllable and a stabilizing
//! CARE solution does not exist. With the weights on the elastic part only and a finite
//! horizon the Riccati solution exists. Where the coefficients are constant (a clamped beam) it
//! tends to the solution of the algebraic equation (the tests check it against the closed form);
//! on the three-beam example the zero-order scene keeps turning after the maneuver (free hinges),
//! the coefficients keep changing and `P` is not the algebraic solution there, but the frozen
//! closed loop has every elastic mode in the left half plane ([`frozen_report`] prints it).
//!
//! The matrices `A, B, d` are tabulated on a grid of `[control.lqr] step` and interpolated
//! linearly in time; the backward integration is the runtime's DOP853 on the matrix state.
//! A torque switch is in the table twice, the value before it and the value after
//! ([`table_times`]), so the interpolated table jumps there as the torque does. [`Lqr`], at the
//! end of this file, is the law the design tabulates, as the solutions run it.

use crate::dynamics::{Dynamics, DynamicsError};
use crate::first_order::synthesis::{FirstOrder, OpenLoop};
use crate::integrate::{integrate, output_grid, IntegratorKind, Settings};
use crate::law::{saturate, unsaturated, ActuatorLaw, Measured};
pub use crate::limits::{gains_refused, MAX_GAINS};
use crate::model::{LqrWeighting, LqrWeights, Model};
use nalgebra::{Complex, DMatrix, DVector};

/// One grid point's `(E_k, x_ref(t_k))` of [`Design::nonlinear_maps`].
pub type DeviationMap = (DMatrix<f64>, DVector<f64>);

/// A designed LQR with the data it was designed on.
#[derive(Debug, Clone)]
pub struct Design {
    /// The law on the first-order state of the design's form.
    pub law: Lqr,
    /// Grid times and the open-loop system there.
    pub times: Vec<f64>,
    pub systems: Vec<OpenLoop>,
    /// The zero-order states on the grid.
    pub zero_states: Vec<DVector<f64>>,
    /// Riccati solution `P(t_k)` and adjoint `s(t_k)`.
    pub p: Vec<DMatrix<f64>>,
    pub s: Vec<DVector<f64>>,
    /// The state weight `Q(t_k)` and the force weight.
    pub q: Vec<DMatrix<f64>>,
    pub r: f64,
    /// The strain energy as a quadratic form of the first-order state: `U = 1/2 x1^T S x1`
    /// (the stiffness `K_qq` of every body on its elastic coordinates).
    pub strain: DMatrix<f64>,
    /// The kinetic energy of the first-order velocities `1/2 x1^T M_T(t_k) x1` on the grid
    /// ([`kinetic_matrix`]).
    pub kinetic: Vec<DMatrix<f64>>,
    /// The torque switches (s): the table holds each twice, before and after.
    pub switches: Vec<f64>,
    /// The collocated velocity sensors of (87) as rows over `x1`.
    pub sensors: DMatrix<f64>,
}

/// The diagonal of `Q` of `weights = "diagonal"`: `q_elastic` on the elastic coordinates,
/// `q_rate` on their rates.
pub fn state_weights(fo: &FirstOrder, w: &LqrWeights) -> DVector<f64> {
    let np = fo.n_pos1();
    let nq = fo.nl.layout.n_q_total();
    let mut q = DVector::zeros(2 * np);
    for k in 0..nq {
        q[np - nq + k] = w.q_elastic;
        q[2 * np - nq + k] = w.q_rate;
    }
    q
}

/// The strain energy `sum_s 1/2 q_s^T K_qq,s q_s` as `1/2 x1^T S x1` on the first-order state of
/// `fo`'s form.
pub fn strain_matrix(fo: &FirstOrder) -> DMatrix<f64> {
    let np = fo.n_pos1();
    let lay = &fo.nl.layout;
    let qbase = np - lay.n_q_total();
    let mut k = DMatrix::zeros(2 * np, 2 * np);
    for (s, sub) in fo.nl.subs.iter().enumerate() {
        let o = qbase + lay.q_off[s];
        k.view_mut((o, o), (lay.n_q[s], lay.n_q[s]))
            .copy_from(&sub.ig.k_q);
    }
    k
}

/// The kinetic energy of the first-order velocities at `(t, x0)` as `1/2 x1^T M_T x1`: the
/// free-joint mass matrix `M` (the `T^T M T` of every body, eqs. 58 and 78) on the free-joint
/// velocities `nu1`, which the paper's form gives as `nu1 = [Pi_21 Pi_22] x1` (59). Unlike
/// `1/2 p^T M_qq p` of the elastic rates alone it does not depend on how a body's motion is split
/// between its axes and its elastic coordinates. Held velocities (planar, fixed root) weigh
/// nothing.
pub fn kinetic_matrix(
    fo: &mut FirstOrder,
    t: f64,
    x0: &[f64],
) -> Result<DMatrix<f64>, DynamicsError> {
    use crate::model::FirstOrderForm;
    let f = fo.free_parts(t, x0)?;
    let mut mm = f.mm;
    for &i in &fo.nl.locked {
        mm[(i, i)] = 0.0;
    }
    let npf = mm.nrows();
    let np = fo.n_pos1();
    let vel = match fo.joints {
        FirstOrderForm::Paper => fo.tied_map(&f.z).0.rows(npf, npf).into_owned(),
        FirstOrderForm::FreeJoint => {
            let mut v = DMatrix::zeros(npf, 2 * np);
            v.view_mut((0, np), (npf, np)).fill_with_identity();
            v
        }
    };
    Ok(vel.transpose() * mm * vel)
}

/// Integrates `sys` from `y0` with DOP853 and returns its state at every one of `times`; a
/// failure names `what` and the time.
pub(crate) fn sample<D: Dynamics>(
    sys: &mut D,
    y0: &[f64],
    times: &[f64],
    tol: (f64, f64),
    what: &str,
) -> Result<Vec<Vec<f64>>, DynamicsError> {
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(times.len());
    let settings = Settings::new(IntegratorKind::Dop853, tol.0, tol.1, 0.0);
    integrate(sys, y0, times, &settings, &mut |_, y| {
        out.push(y.to_vec());
        Ok(())
    })
    .map_err(|e| DynamicsError {
        t: times[out.len().min(times.len() - 1)],
        message: format!("{what} failed: {e}"),
    })?;
    Ok(out)
}

/// Evaluates `fo`'s inputs at `times[i]` on the piece before a switch when the table holds that
/// time twice and `i` is the first of the pair, else on the piece after.
pub(crate) fn on_piece(fo: &mut FirstOrder, times: &[f64], i: usize) {
    let t = times[i];
    if times.get(i + 1) == Some(&t) {
        fo.begin_segment(t - 1e-9, t);
    } else {
        fo.begin_segment(t, t + 1e-9);
    }
}

/// The table's times: a grid of `step` up to `t_end` with every torque switch (`switches`)
/// held twice, the value before and the value after, so that the linear interpolation of the
/// table jumps where the torque does instead of smearing the jump over a step.
pub fn table_times(t_end: f64, step: f64, switches: &[f64]) -> Vec<f64> {
    let inside: Vec<f64> = switches
        .iter()
        .copied()
        .filter(|&b| b > 0.0 && b < t_end - 1e-9)
        .collect();
    let mut times: Vec<f64> = output_grid(t_end, step)
        .into_iter()
        .filter(|t| inside.iter().all(|b| (t - b).abs() > 1e-9))
        .collect();
    for b in inside {
        times.push(b);
        times.push(b);
    }
    times.sort_by(f64::total_cmp);
    times
}

/// `times` without repeats, and for every entry of `times` its index there.
pub(crate) fn unique(times: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut u: Vec<f64> = Vec::with_capacity(times.len());
    let mut idx = Vec::with_capacity(times.len());
    for &t in times {
        if u.last() != Some(&t) {
            u.push(t);
        }
        idx.push(u.len() - 1);
    }
    (u, idx)
}

/// The open-loop first-order system (78) of `fo` (its form) at each of `times` along the
/// zero-order trajectory of `model`: what the LQR is designed on, for a caller that designs its
/// own (the Python package's `linearize`). `times` do not decrease; a time at a torque switch
/// takes the piece after it, or, given twice, the piece before, then the piece after.
pub fn open_loop_along(
    fo: &mut FirstOrder,
    model: &Model,
    times: &[f64],
) -> Result<Vec<OpenLoop>, DynamicsError> {
    Ok(tabulate(fo, model, times)?.0)
}

/// The open-loop system of `fo` on `times` along the zero-order trajectory of `model`.
pub(crate) fn tabulate(
    fo: &mut FirstOrder,
    model: &Model,
    times: &[f64],
) -> Result<(Vec<OpenLoop>, Vec<DVector<f64>>), DynamicsError> {
    let mut zero = fo.zero.clone();
    let x0 = crate::zero_order::ZeroOrder::initial_state(model);
    let (ut, idx) = unique(times);
    let at: Vec<Vec<f64>> = sample(
        &mut zero,
        x0.as_slice(),
        &ut,
        (1e-11, 1e-13),
        "the zero-order trajectory of the LQR design",
    )?;
    let states: Vec<DVector<f64>> = idx
        .iter()
        .map(|&i| DVector::from_column_slice(&at[i]))
        .collect();
    let mut systems = Vec::with_capacity(times.len());
    for (i, (&t, x)) in times.iter().zip(&states).enumerate() {
        // A torque switch is in the table twice: the piece before it, then the piece after.
        on_piece(fo, times, i);
        systems.push(fo.open_system(t, x.as_slice())?.0);
    }
    Ok((systems, states))
}

/// Backward Riccati and adjoint equations in reversed time `tau = T - t`, state `[vec P; s]`.
struct Backward<'a> {
    switches: &'a [f64],
    t_end: f64,
    times: &'a [f64],
    sys: &'a [OpenLoop],
    q: &'a [DMatrix<f64>],
    r: f64,
    feedforward: bool,
    n: usize,
    /// Work matrices of [`Backward::rhs`], kept between calls: a design evaluates it tens of
    /// thousands of times on `n x n` matrices, and temporaries made it mostly allocation
    /// and copying.
    work: RiccatiWork,
}

/// The work memory of [`Backward::rhs`] (see there).
struct RiccatiWork {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    p: DMatrix<f64>,
    pa: DMatrix<f64>,
    pb: DMatrix<f64>,
    k: DMatrix<f64>,
    dp: DMatrix<f64>,
}

impl RiccatiWork {
    fn new(n: usize, n_u: usize) -> RiccatiWork {
        RiccatiWork {
            a: DMatrix::zeros(n, n),
            b: DMatrix::zeros(n, n_u),
            d: DVector::zeros(n),
            p: DMatrix::zeros(n, n),
            pa: DMatrix::zeros(n, n),
            pb: DMatrix::zeros(n, n_u),
            k: DMatrix::zeros(n_u, n),
            dp: DMatrix::zeros(n, n),
        }
    }
}

/// `A, B, d` at `t` from the table, linear in time between grid points.
pub(crate) fn interpolate(
    times: &[f64],
    sys: &[OpenLoop],
    t: f64,
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    let (k, k1, w) = bracket(times, t);
    let (s0, s1) = (&sys[k], &sys[k1]);
    (
        &s0.a * (1.0 - w) + &s1.a * w,
        &s0.b * (1.0 - w) + &s1.b * w,
        &s0.d * (1.0 - w) + &s1.d * w,
    )
}

/// `out = x (1 - w) + z w` entry by entry (a table entry between two grid points, the same
/// expression as [`interpolate`]), in place.
pub(crate) fn lerp_into(out: &mut [f64], x: &[f64], z: &[f64], w: f64) {
    assert!(out.len() == x.len() && out.len() == z.len());
    for ((v, x), z) in out.iter_mut().zip(x).zip(z) {
        *v = x * (1.0 - w) + z * w;
    }
}

/// The square matrix `m` from a Riccati state `y` (column-major), symmetrized as
/// `(Y + Y^T) / 2`: the integrator's error does not keep it symmetric.
pub(crate) fn symmetrized_into(m: &mut DMatrix<f64>, y: &[f64]) {
    let n = m.nrows();
    assert!(m.ncols() == n && y.len() == n * n);
    for (j, col) in m.as_mut_slice().chunks_exact_mut(n).enumerate() {
        for (i, v) in col.iter_mut().enumerate() {
            *v = 0.5 * (y[i + n * j] + y[j + n * i]);
        }
    }
}

/// Grid interval `(k, k + 1)` holding `t` (clamped to the table) and the weight of `k + 1`.
pub(crate) fn bracket(times: &[f64], t: f64) -> (usize, usize, f64) {
    let n = times.len();
    if n < 2 {
        return (0, 0, 0.0);
    }
    let k = times
        .partition_point(|&s| s <= t)
        .saturating_sub(1)
        .min(n - 2);
    let w = ((t - times[k]) / (times[k + 1] - times[k])).clamp(0.0, 1.0);
    (k, k + 1, w)
}

impl Dynamics for Backward<'_> {
    fn dim(&self) -> usize {
        self.n * self.n + self.n
    }
    /// `-P' = A^T P + P A - P B R^-1 B^T P + Q` and `-s' = (A - B K)^T s + P d` on the work
    /// matrices. With `P` symmetric, `A^T P = (P A)^T` and `B^T P = (P B)^T`, so one `n^3`
    /// product is made where the equation reads two. Every entry is the same floating-point
    /// expression, in the same order, as the equations' matrix products (the tests check it):
    /// the design does not move with this speed-up.
    fn rhs(&mut self, tau: f64, y: &[f64], dy: &mut [f64]) -> Result<(), DynamicsError> {
        let n = self.n;
        let t = self.t_end - tau;
        let (k0, k1, w) = bracket(self.times, t);
        let (s0, s1) = (&self.sys[k0], &self.sys[k1]);
        let RiccatiWork {
            a,
            b,
            d,
            p,
            pa,
            pb,
            k,
            dp,
        } = &mut self.work;
        // A, B, d at t, linear between grid points (as `interpolate`).
        lerp_into(a.as_mut_slice(), s0.a.as_slice(), s1.a.as_slice(), w);
        lerp_into(b.as_mut_slice(), s0.b.as_slice(), s1.b.as_slice(), w);
        lerp_into(d.as_mut_slice(), s0.d.as_slice(), s1.d.as_slice(), w);
        symmetrized_into(p, &y[..n * n]);
        pa.gemm(1.0, p, a, 0.0);
        pb.gemm(1.0, p, b, 0.0);
        // K = B^T P / r = (P B)^T / r
        pb.transpose_to(k);
        *k /= self.r;
        // dp = (P A)^T + P A - (P B) K + Q(t)
        dp.gemm(1.0, pb, k, 0.0);
        let (q0, q1) = (self.q[k0].as_slice(), self.q[k1].as_slice());
        let pa = pa.as_slice();
        for (j, col) in dp.as_mut_slice().chunks_exact_mut(n).enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                let ij = i + n * j;
                *v = ((pa[j + n * i] + pa[ij]) - *v) + (q0[ij] * (1.0 - w) + q1[ij] * w);
            }
        }
        dy[..n * n].copy_from_slice(dp.as_slice());
        if self.feedforward {
            // n^2 n_u: cheap beside P A.
            let s = DVector::from_column_slice(&y[n * n..]);
            let acl = &*a - &*b * &*k;
            let ds = acl.transpose() * &s + &*p * &*d;
            dy[n * n..].copy_from_slice(ds.as_slice());
        } else {
            dy[n * n..].iter_mut().for_each(|v| *v = 0.0);
        }
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.switches.iter().map(|&b| self.t_end - b).collect()
    }
    fn state_name(&self, i: usize) -> String {
        let n = self.n;
        if i < n * n {
            format!("Riccati P[{}, {}]", i % n, i / n)
        } else {
            format!("adjoint s[{}]", i - n * n)
        }
    }
}

/// Designs the LQR of `model`'s `[control.lqr]` on the first-order form of `fo`.
pub fn design(fo: &mut FirstOrder, model: &Model) -> Result<Design, DynamicsError> {
    let w = model.lqr.clone().ok_or_else(|| DynamicsError {
        t: 0.0,
        message: "the model has no `[control.lqr]` weights".into(),
    })?;
    // The Riccati equation starts `tail` past the horizon: over the run the gains are then
    // those of a horizon that does not close (the terminal weight's effect decays backward).
    let t_end = w.horizon.unwrap_or(model.simulation.t_end) + w.tail;
    if t_end / w.step > MAX_GAINS {
        return Err(DynamicsError {
            t: 0.0,
            message: gains_refused(w.step, t_end).to_string(),
        });
    }
    let switches: Vec<f64> = fo.zero.breakpoints();
    let times = table_times(t_end, w.step, &switches);
    let (systems, zero_states) = tabulate(fo, model, &times)?;
    let strain = strain_matrix(fo);
    let kinetic: Vec<DMatrix<f64>> = times
        .iter()
        .zip(&zero_states)
        .enumerate()
        .map(|(i, (&t, x0))| {
            on_piece(fo, &times, i);
            kinetic_matrix(fo, t, x0.as_slice())
        })
        .collect::<Result<_, DynamicsError>>()?;
    let q: Vec<DMatrix<f64>> = match w.weighting {
        LqrWeighting::Diagonal => {
            vec![DMatrix::from_diagonal(&state_weights(fo, &w)); times.len()]
        }
        LqrWeighting::Energy => kinetic
            .iter()
            .map(|m| &strain * w.q_elastic + m * w.q_rate)
            .collect(),
    };
    let n = strain.nrows();
    let mut back = Backward {
        switches: &switches,
        t_end,
        times: &times,
        sys: &systems,
        q: &q,
        r: w.r,
        feedforward: w.feedforward,
        n,
        work: RiccatiWork::new(n, systems.first().map_or(0, |s| s.b.ncols())),
    };
    let mut y0 = vec![0.0; n * n + n];
    y0[..n * n].copy_from_slice(q[q.len() - 1].as_slice());
    let (ut, idx) = unique(&times);
    let taus: Vec<f64> = ut.iter().rev().map(|&t| t_end - t).collect();
    let mut back_out = sample(
        &mut back,
        &y0,
        &taus,
        (1e-9, 1e-9),
        "the backward Riccati integration",
    )?;
    back_out.reverse();
    let out: Vec<&Vec<f64>> = idx.iter().map(|&i| &back_out[i]).collect();
    let nu = model.actuators.len();
    let mut law = Lqr {
        times: times.clone(),
        n_x: n,
        n_u: nu,
        gains: Vec::with_capacity(times.len() * nu * n),
        feedforward: Vec::with_capacity(times.len() * nu),
        reference: Vec::new(),
        limit: model.force_limit,
        enabled: model.control.enabled,
    };
    let mut ps = Vec::with_capacity(times.len());
    let mut ss = Vec::with_capacity(times.len());
    for (y, sys) in out.iter().zip(&systems) {
        let p = DMatrix::from_column_slice(n, n, &y[..n * n]);
        let p = (&p + p.transpose()) * 0.5;
        let s = DVector::from_column_slice(&y[n * n..]);
        let k = sys.b.transpose() * &p / w.r;
        let uff = -(sys.b.transpose() * &s) / w.r;
        for i in 0..nu {
            for j in 0..n {
                law.gains.push(k[(i, j)]);
            }
        }
        law.feedforward.extend(uff.iter());
        ps.push(p);
        ss.push(s);
    }
    Ok(Design {
        law,
        times,
        systems,
        zero_states,
        p: ps,
        s: ss,
        q,
        r: w.r,
        strain,
        kinetic,
        switches,
        sensors: fo.velocity_sensors(),
    })
}

impl Design {
    /// Index of the grid point nearest `t`.
    pub fn index(&self, t: f64) -> usize {
        let k = self.times.partition_point(|&s| s < t);
        if k == 0 {
            0
        } else if k >= self.times.len() {
            self.times.len() - 1
        } else if (self.times[k] - t).abs() < (t - self.times[k - 1]).abs() {
            k
        } else {
            k - 1
        }
    }

    /// `K(t_k)` as a matrix.
    pub fn gain(&self, k: usize) -> DMatrix<f64> {
        let (nu, nx) = (self.law.n_u, self.law.n_x);
        DMatrix::from_row_slice(nu, nx, &self.law.gains[k * nu * nx..(k + 1) * nu * nx])
    }

    /// Relative residual of the algebraic Riccati equation at the frozen coefficients of grid
    /// point `k`: `|A^T P + P A - P B R^-1 B^T P + Q|_max / |Q|_max`.
    pub fn are_residual(&self, k: usize) -> f64 {
        let (sys, p) = (&self.systems[k], &self.p[k]);
        let res = sys.a.transpose() * p + p * &sys.a - p * &sys.b * sys.b.transpose() * p / self.r
            + &self.q[k];
        res.amax() / self.q[k].amax().max(1e-300)
    }

    /// Eigenvalues of the frozen closed loop `A - B K` at grid point `k`, sorted by real part.
    pub fn closed_loop_eigenvalues(&self, k: usize) -> Vec<Complex<f64>> {
        let sys = &self.systems[k];
        let acl = &sys.a - &sys.b * self.gain(k);
        sorted(acl.complex_eigenvalues().iter().copied().collect())
    }

    /// Eigenvalues of the frozen open loop `A` at grid point `k`.
    pub fn open_loop_eigenvalues(&self, k: usize) -> Vec<Complex<f64>> {
        sorted(
            self.systems[k]
                .a
                .complex_eigenvalues()
                .iter()
                .copied()
                .collect(),
        )
    }

    /// How far the actuators can cancel the disturbance at grid point `k`: `(|d|, |d - B u_ls|)`
    /// (2-norms), `u_ls = -B^+ d` the least-squares force through the input matrix.
    pub fn disturbance_reach(&self, k: usize) -> (f64, f64) {
        let sys = &self.systems[k];
        let svd = sys.b.clone().svd(true, true);
        let u = svd
            .solve(&(-&sys.d), 1e-12 * svd.singular_values.max())
            .unwrap_or_else(|_| DVector::zeros(sys.b.ncols()));
        (sys.d.norm(), (&sys.d + &sys.b * u).norm())
    }

    /// Number of independent left null vectors `w` with `w^T [A B] = 0` at grid point `k` (the
    /// PBH test at `lambda = 0`): the uncontrollable modes at zero, counted by their geometric
    /// multiplicity.
    pub fn uncontrollable_at_zero(&self, k: usize) -> usize {
        let sys = &self.systems[k];
        let n = sys.a.nrows();
        let mut ab = DMatrix::zeros(n, n + sys.b.ncols());
        ab.view_mut((0, 0), (n, n)).copy_from(&sys.a);
        ab.view_mut((0, n), (n, sys.b.ncols())).copy_from(&sys.b);
        let sv = ab.singular_values();
        let top = sv.max();
        n - sv.iter().filter(|&&s| s > 1e-9 * top).count()
    }
}

pub(crate) fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    v
}

/// The frozen-coefficient report: at each of `at` (s), the closed-loop eigenvalues of `A - B K`
/// split by size into the slow ones (`|lambda| < slow` rad/s: rigid-body modes, the
/// perturbations of the momenta and the overall attitude, which `Q` does not weight and internal
/// forces cannot move) and the rest (the elastic modes, and rigid-body ones the law moves or the
/// maneuver's rates couple: the split is by size, not by kind), with the largest real part of
/// each group, open and closed loop, and the open loop's frequencies `|Im lambda|` of the fast
/// group (rad/s, each pair once) to check against the structure's.
pub fn frozen_report(d: &Design, at: &[f64], slow: f64) -> String {
    let mut s = String::new();
    let worst = |v: &[Complex<f64>], fast: bool| {
        v.iter()
            .filter(|c| (c.norm() >= slow) == fast)
            .map(|c| c.re)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    for &t in at {
        let k = d.index(t);
        let ev = d.closed_loop_eigenvalues(k);
        let ol = d.open_loop_eigenvalues(k);
        let n_slow = ev.iter().filter(|c| c.norm() < slow).count();
        let reach = d.disturbance_reach(k);
        let mut freq: Vec<f64> = ol.iter().filter(|c| c.im >= slow).map(|c| c.im).collect();
        freq.sort_by(f64::total_cmp);
        let freq: Vec<String> = freq.iter().map(|w| format!("{w:.4}")).collect();
        s += &format!(
            "t = {:.2} s: {} closed-loop eigenvalues; {} with |lambda| >= {slow} (elastic, and \
             rigid-body ones moved by the law or the maneuver's rates) with Re <= {:.4e} (open \
             loop {:.4e}); {n_slow} slow (|lambda| < {slow}, rigid-body) with Re <= {:.4e} (open \
             loop {:.4e}); rank deficiency of [A B] {}; ARE residual {:.1e}; disturbance |d| \
             {:.3e}, left after the least-squares force through B {:.3e}; open-loop frequencies \
             |Im lambda| >= {slow}: [{}] rad/s\n",
            d.times[k],
            ev.len(),
            ev.len() - n_slow,
            worst(&ev, true),
            worst(&ol, true),
            worst(&ev, false),
            worst(&ol, false),
            d.uncontrollable_at_zero(k),
            d.are_residual(k),
            reach.0,
            reach.1,
            freq.join(", ")
        );
    }
    s
}

impl Design {
    /// The same law on the nonlinear state: `u = u_ff - K E (x - x_ref)`, `x_ref` the zero-order
    /// state in the nonlinear layout (no elastic motion) and `E` the map of a nonlinear deviation
    /// to the first-order state (`U_11 = C_10 dR_1`, `beta_s = D_s0 dtheta_s`, velocities and
    /// elastic coordinates as they are; for the paper's form the least-squares tied state
    /// `(Pi^T Pi)^-1 Pi^T x_free`).
    pub fn nonlinear_law(&self, fo: &mut FirstOrder) -> Result<Lqr, DynamicsError> {
        let np = fo.nl.layout.n_pos();
        let nu = self.law.n_u;
        let mut law = self.law.clone();
        law.n_x = 2 * np;
        law.gains = Vec::with_capacity(self.times.len() * nu * 2 * np);
        law.reference = Vec::with_capacity(self.times.len() * 2 * np);
        for (k, (e, xr)) in self.nonlinear_maps(fo)?.iter().enumerate() {
            let g = self.gain(k) * e;
            for i in 0..nu {
                for j in 0..2 * np {
                    law.gains.push(g[(i, j)]);
                }
            }
            law.reference.extend(xr.iter());
        }
        Ok(law)
    }

    /// At every grid point `t_k`, the map `E_k` of a nonlinear deviation to the first-order
    /// state (`x1 ~ E_k (x - x_ref)`, see [`Design::nonlinear_law`]) and the zero-order state
    /// `x_ref(t_k)` in the nonlinear layout.
    pub fn nonlinear_maps(&self, fo: &mut FirstOrder) -> Result<Vec<DeviationMap>, DynamicsError> {
        use crate::kinematics::{angular_velocity_matrix, direction_cosines};
        use crate::model::FirstOrderForm;
        use nalgebra::Vector3;
        let lay = fo.nl.layout.clone();
        let (nb, np) = (lay.n_bodies, lay.n_pos());
        let n0p = 3 + 3 * nb;
        let mut out = Vec::with_capacity(self.times.len());
        for (&t, x0) in self.times.iter().zip(&self.zero_states) {
            let mut xr = DVector::zeros(2 * np);
            xr.rows_mut(0, n0p).copy_from(&x0.rows(0, n0p));
            xr.rows_mut(np, n0p).copy_from(&x0.rows(n0p, n0p));
            let th = |s: usize| Vector3::new(xr[3 + 3 * s], xr[4 + 3 * s], xr[5 + 3 * s]);
            let mut e = DMatrix::<f64>::identity(2 * np, 2 * np);
            e.view_mut((0, 0), (3, 3))
                .copy_from(&DMatrix::from_column_slice(
                    3,
                    3,
                    direction_cosines(&th(0)).as_slice(),
                ));
            for s in 0..nb {
                e.view_mut((3 + 3 * s, 3 + 3 * s), (3, 3))
                    .copy_from(&DMatrix::from_column_slice(
                        3,
                        3,
                        angular_velocity_matrix(&th(s)).as_slice(),
                    ));
            }
            if fo.joints == FirstOrderForm::Paper {
                fo.begin_segment(t, t + 1e-9);
                let z = fo.zero_data(t, x0.as_slice())?;
                let (pi, _) = fo.tied_map(&z);
                let pinv = (pi.transpose() * &pi)
                    .cholesky()
                    .ok_or_else(|| DynamicsError {
                        t,
                        message: "the constraint (59) has dependent coordinates".into(),
                    })?
                    .solve(&pi.transpose());
                e = pinv * e;
            }
            out.push((e, xr));
        }
        Ok(out)
    }
}

/// Strain energy of a snapshot (J): `sum_s 1/2 q_s^T K_qq q_s`. Unlike [`elastic_energy`] it
/// does not depend on how the motion is split between the body axes and the elastic
/// coordinates (a nearly dependent basis, like beam 1's four half-beam functions in the
/// three-beam example, lets `p` carry near-rigid rotations whose `1/2 p^T M_qq p` the rigid rates
/// cancel in the total): the measure of residual vibration `flexmb control` reports.
pub fn strain_energy(
    nl: &crate::nonlinear::Nonlinear,
    bodies: &[crate::output::BodySnapshot],
) -> f64 {
    nl.subs
        .iter()
        .zip(bodies)
        .filter(|(_, b)| !b.q.is_empty())
        .map(|(sub, b)| {
            let q = DVector::from_column_slice(&b.q);
            0.5 * q.dot(&(&sub.ig.k_q * &q))
        })
        .sum()
}

/// Elastic energy of a snapshot (J): `sum_s 1/2 p_s^T M_qq p_s + 1/2 q_s^T K_qq q_s`, the
/// vibration energy of the beams relative to their body axes.
pub fn elastic_energy(
    nl: &crate::nonlinear::Nonlinear,
    bodies: &[crate::output::BodySnapshot],
) -> f64 {
    let mut e = 0.0;
    for (sub, b) in nl.subs.iter().zip(bodies) {
        if b.q.is_empty() {
            continue;
        }
        let q = DVector::from_column_slice(&b.q);
        let p = DVector::from_column_slice(&b.p);
        e += 0.5 * p.dot(&(&sub.ig.m_q * &p)) + 0.5 * q.dot(&(&sub.ig.k_q * &q));
    }
    e
}

/// A time-varying state feedback with feedforward, `u = sat(u_ff(t) - K(t) (x - x_ref(t)))`,
/// tabulated at `times` and interpolated linearly. `K` is stored row-major per instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    pub times: Vec<f64>,
    pub n_x: usize,
    pub n_u: usize,
    /// `K(t_k)`, `n_u x n_x` row-major, one after the other.
    pub gains: Vec<f64>,
    /// `u_ff(t_k)`, `n_u` each.
    pub feedforward: Vec<f64>,
    /// `x_ref(t_k)`, `n_x` each, or empty (reference zero: the first-order state).
    pub reference: Vec<f64>,
    pub limit: Option<f64>,
    pub enabled: bool,
}

impl Lqr {
    /// Interval index and weight of `t` (clamped to the table).
    fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.times.len();
        if n < 2 || t <= self.times[0] {
            return (0, 0.0);
        }
        if t >= self.times[n - 1] {
            return (n - 2, 1.0);
        }
        let k = self
            .times
            .partition_point(|&s| s <= t)
            .saturating_sub(1)
            .min(n - 2);
        let w = (t - self.times[k]) / (self.times[k + 1] - self.times[k]);
        (k, w)
    }

    /// The gain `K(t)` entry `(i, j)`, interpolated.
    pub fn gain(&self, t: f64, i: usize, j: usize) -> f64 {
        let (k, w) = self.locate(t);
        let at = |k: usize| self.gains[(k * self.n_u + i) * self.n_x + j];
        (1.0 - w) * at(k) + w * at((k + 1).min(self.times.len() - 1))
    }
}

impl Lqr {
    /// The forces before saturation; `false` (and zeros) when the law does not apply.
    fn unsaturated_forces(&self, m: &Measured, out: &mut [f64]) -> bool {
        if !self.enabled || self.times.is_empty() || m.state.len() != self.n_x {
            out.iter_mut().for_each(|o| *o = 0.0);
            return false;
        }
        let (k, w) = self.locate(m.t);
        let k1 = (k + 1).min(self.times.len() - 1);
        let (nx, nu) = (self.n_x, self.n_u);
        for (i, o) in out.iter_mut().enumerate().take(nu) {
            let mut u =
                (1.0 - w) * self.feedforward[k * nu + i] + w * self.feedforward[k1 * nu + i];
            let g0 = &self.gains[(k * nu + i) * nx..(k * nu + i + 1) * nx];
            let g1 = &self.gains[(k1 * nu + i) * nx..(k1 * nu + i + 1) * nx];
            for j in 0..nx {
                let mut x = m.state[j];
                if !self.reference.is_empty() {
                    x -= (1.0 - w) * self.reference[k * nx + j] + w * self.reference[k1 * nx + j];
                }
                u -= ((1.0 - w) * g0[j] + w * g1[j]) * x;
            }
            *o = u;
        }
        true
    }
}

impl ActuatorLaw for Lqr {
    fn forces(&self, m: &Measured, out: &mut [f64]) {
        self.unsaturated_forces(m, out);
        for o in out.iter_mut() {
            *o = saturate(*o, self.limit);
        }
    }
    fn active(&self) -> bool {
        self.enabled
    }
    /// The table's nodes strictly between its first and last time: `K`, `u_ff` and `x_ref`
    /// are linear in time between them (and jump at a torque switch, held twice), so the
    /// right-hand side is smooth on each interval and kinked at the nodes.
    fn breakpoints(&self) -> Vec<f64> {
        if !self.enabled || self.times.len() < 3 {
            return Vec::new();
        }
        let (first, last) = (self.times[0], self.times[self.times.len() - 1]);
        let mut v: Vec<f64> = self
            .times
            .iter()
            .copied()
            .filter(|&t| t > first && t < last)
            .collect();
        v.dedup();
        v
    }
    /// `du/dx = -K(t)` where the force is inside its limit; the law reads the time and the
    /// state only (the tabulated feedforward and reference depend on time).
    fn sensitivities(&self, m: &Measured, _du_dy: &mut [f64], du_dstate: &mut [f64]) -> bool {
        let mut u = vec![0.0; self.n_u];
        if !self.unsaturated_forces(m, &mut u) {
            return true;
        }
        for (i, &ui) in u.iter().enumerate() {
            if unsaturated(ui, self.limit) {
                for j in 0..self.n_x {
                    du_dstate[i * self.n_x + j] = -self.gain(m.t, i, j);
                }
            }
        }
        true
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A deterministic pseudo-random matrix with entries in [-1, 1).
    pub(crate) fn noise(r: usize, c: usize, seed: u64) -> DMatrix<f64> {
        let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        DMatrix::from_fn(r, c, |_, _| {
            z ^= z << 13;
            z ^= z >> 7;
            z ^= z << 17;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
    }

    /// `Backward::rhs` (in place, one `n^3` product) against the Riccati and adjoint equations
    /// with every product formed, as the rhs was written before it worked in place
    /// (`A^T P + P A - (B^T P)^T K + Q`, `K = B^T P / r`, `(A - B K)^T s + P d`): the same
    /// bits, on a `P` that is not quite symmetric (as the integrator hands it over), twice on
    /// other inputs (the second call runs on the work matrices the first one left). The sizes
    /// are over nalgebra's small-matrix threshold (5), as the designs' are.
    #[test]
    fn the_in_place_riccati_rhs_is_the_equation() {
        let (n, nu) = (9, 6);
        let sys: Vec<OpenLoop> = (0..2)
            .map(|k| OpenLoop {
                a: noise(n, n, 1 + k),
                b: noise(n, nu, 3 + k),
                d: noise(n, 1, 5 + k).column(0).into_owned(),
            })
            .collect();
        let q: Vec<DMatrix<f64>> = (0..2)
            .map(|k| {
                let m = noise(n, n, 7 + k);
                &m * m.transpose()
            })
            .collect();
        let times = [0.0, 1.0];
        let (r, t_end) = (0.3, 1.0);
        let mut back = Backward {
            switches: &[],
            t_end,
            times: &times,
            sys: &sys,
            q: &q,
            r,
            feedforward: true,
            n,
            work: RiccatiWork::new(n, nu),
        };
        for (tau, seed) in [(0.9, 11), (0.4, 21)] {
            let sym = noise(n, n, seed);
            let p_in = &sym * sym.transpose() + noise(n, n, seed + 1) * 1e-9;
            let s = noise(n, 1, seed + 2).column(0).into_owned();
            let mut y = p_in.as_slice().to_vec();
            y.extend(s.iter());
            let mut dy = vec![f64::NAN; n * n + n];
            back.rhs(tau, &y, &mut dy).unwrap();
            let t = t_end - tau;
            let (a, b, d) = interpolate(&times, &sys, t);
            let p = (&p_in + p_in.transpose()) * 0.5;
            let bt_p = b.transpose() * &p;
            let k = &bt_p / r;
            let qt = &q[0] * (1.0 - t) + &q[1] * t;
            let dp = a.transpose() * &p + &p * &a - bt_p.transpose() * &k + qt;
            let acl = &a - &b * &k;
            let ds = acl.transpose() * &s + &p * &d;
            let mut expected = dp.as_slice().to_vec();
            expected.extend(ds.iter());
            assert!(expected.iter().all(|v| v.is_finite()));
            assert_eq!(dy, expected, "tau = {tau}");
        }
    }
}
