//! Output feedback for the first-order system (78): a Kalman-Bucy observer of what the model's
//! sensors measure, and the LQR of `crate::control::lqr` run on its estimate.
//!
//! Sensors ([`outputs`]): the collocated velocity sensors of (87) at the actuators
//! (`d_i^T Phi_i p`), the root's attitude perturbation `beta_11` and, for every hinge, the
//! rotation of the child relative to its parent's axes, which the paper's constraint (59) ties to
//! the parent's slope at the hinge (`Psi_p(L_pq) q_p`). Rows that are identically zero (out of
//! the plane of a planar scene) are left out.
//!
//! The observer `x^' = A x^ + B u + d + L (y - C x^)` knows the inputs and the maneuver's
//! disturbance `d`. Its gain `L = S C^T V^-1` comes from the dual (filter) Riccati equation
//! integrated forward along the zero-order trajectory,
//!
//! ```text
//! S' = A S + S A^T + W - S C^T V^-1 C S,      S(0) = S_0,
//! ```
//!
//! `W = w I` on the velocity rows (where the forces enter), `V` diagonal (sensor noise),
//! `S_0 = s_0 I` (the initial estimate's uncertainty). The estimation error obeys
//! `e' = (A - L C) e`.
//!
//! The root's position perturbation `U_11` is not observed by any of these sensors, and nothing
//! depends on it (translation invariance: its columns of `A` vanish outside its own rows, which
//! [`Design::u11_coupling`] measures); `Q` does not weigh it, so `K` has no entry on it. The
//! estimation error and the frozen eigenvalues are therefore judged on the rest of the state
//! (`U_11` rows and columns removed: exact, as the system is block triangular).

use crate::control::lqr::{
    bracket, interpolate, lerp_into, sample, sorted, symmetrized_into, unique, Design,
};
use crate::dynamics::{Dynamics, DynamicsError};
use crate::first_order::synthesis::{FirstOrder, OpenLoop};
use crate::law::{ActuatorLaw, Measured};
pub use crate::limits::ObserverWeights;
use nalgebra::{Complex, DMatrix, DVector};

/// The measured outputs `y = C x1` of `fo`'s form and the noise variance of each row.
pub fn outputs(fo: &FirstOrder, w: &ObserverWeights) -> (DMatrix<f64>, DVector<f64>) {
    let cv = fo.velocity_sensors();
    let n = cv.ncols();
    let np = n / 2;
    let lay = &fo.nl.layout;
    let qbase = np - lay.n_q_total();
    let mut rows: Vec<(DVector<f64>, f64)> = Vec::new();
    for i in 0..cv.nrows() {
        rows.push((cv.row(i).transpose(), w.velocity_noise));
    }
    // The root's attitude perturbation: beta_11 (both forms put it after U_11).
    for i in 0..3 {
        let mut r = DVector::zeros(n);
        r[3 + i] = 1.0;
        rows.push((r, w.angle_noise));
    }
    // Joint angles: the child's rotation relative to its parent's axes, Psi_p(L_pq) q_p.
    for (s, psi) in fo.psi_hinge().iter().enumerate() {
        let Some(p) = fo.nl.parent[s] else { continue };
        for i in 0..3 {
            let mut r = DVector::zeros(n);
            for k in 0..lay.n_q[p] {
                r[qbase + lay.q_off[p] + k] = psi[(i, k)];
            }
            rows.push((r, w.angle_noise));
        }
    }
    // Planar scenes: out-of-plane rows read held coordinates only; drop the rows that read
    // nothing, and the held coordinates.
    let held: Vec<usize> = held_coordinates(fo);
    rows.retain(|(r, _)| {
        r.iter()
            .enumerate()
            .any(|(j, v)| *v != 0.0 && !held.contains(&j))
    });
    let mut c = DMatrix::zeros(rows.len(), n);
    let mut v = DVector::zeros(rows.len());
    for (i, (r, var)) in rows.into_iter().enumerate() {
        c.row_mut(i).copy_from(&r.transpose());
        v[i] = var;
    }
    (c, v)
}

/// Indices of `x1` the first order holds at zero (out-of-plane motion of a planar scene, a fixed
/// root) in the paper's form: the rigid rows of the root that the nonlinear model locks.
fn held_coordinates(fo: &FirstOrder) -> Vec<usize> {
    use crate::model::FirstOrderForm;
    let np = fo.n_pos1();
    let lay = &fo.nl.layout;
    let npf = lay.n_pos();
    let mut h = Vec::new();
    for &i in &fo.nl.locked {
        // `locked` indexes the free-joint velocities; the root's six map one to one to both forms.
        let j = match fo.joints {
            FirstOrderForm::FreeJoint => Some(i),
            FirstOrderForm::Paper if i < 6 => Some(i),
            FirstOrderForm::Paper => None,
        };
        if let Some(j) = j {
            if j < npf {
                h.push(j);
                h.push(np + j);
            }
        }
    }
    h
}

/// The dual Riccati equation of the observer, state `vec S`.
struct Dual<'a> {
    switches: &'a [f64],
    times: &'a [f64],
    sys: &'a [OpenLoop],
    c: &'a DMatrix<f64>,
    v_inv: DVector<f64>,
    w: f64,
    n: usize,
    /// Work matrices of [`Dual::rhs`], kept between calls (as the LQR's backward Riccati
    /// equation: tens of thousands of `n x n` evaluations per design).
    work: DualWork,
}

/// The work memory of [`Dual::rhs`]: `A(t)`, `S`, `A S`, `C S`, `V^-1 C S`, `(C S)^T`.
struct DualWork {
    a: DMatrix<f64>,
    s: DMatrix<f64>,
    as_: DMatrix<f64>,
    cs: DMatrix<f64>,
    vcs: DMatrix<f64>,
    cs_t: DMatrix<f64>,
}

impl DualWork {
    /// For `n` states and `m` outputs.
    fn new(n: usize, m: usize) -> DualWork {
        DualWork {
            a: DMatrix::zeros(n, n),
            s: DMatrix::zeros(n, n),
            as_: DMatrix::zeros(n, n),
            cs: DMatrix::zeros(m, n),
            vcs: DMatrix::zeros(m, n),
            cs_t: DMatrix::zeros(n, m),
        }
    }
}

impl Dynamics for Dual<'_> {
    fn dim(&self) -> usize {
        self.n * self.n
    }
    /// `S' = A S + S A^T - S C^T V^-1 C S + W` in place: with `S` symmetric, `S A^T = (A S)^T`,
    /// so one `n^3` product where the equation reads two.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), DynamicsError> {
        let n = self.n;
        let (k0, k1, w) = bracket(self.times, t);
        let (a0, a1) = (&self.sys[k0].a, &self.sys[k1].a);
        let DualWork {
            a,
            s,
            as_,
            cs,
            vcs,
            cs_t,
        } = &mut self.work;
        lerp_into(a.as_mut_slice(), a0.as_slice(), a1.as_slice(), w);
        symmetrized_into(s, y);
        as_.gemm(1.0, a, s, 0.0);
        cs.gemm(1.0, self.c, s, 0.0);
        vcs.copy_from(cs);
        for (i, mut r) in vcs.row_iter_mut().enumerate() {
            r *= self.v_inv[i];
        }
        // dy = -(C S)^T V^-1 C S, then + A S + (A S)^T + W
        cs.transpose_to(cs_t);
        let mut ds = nalgebra::DMatrixViewMut::from_slice(dy, n, n);
        ds.gemm(-1.0, cs_t, vcs, 0.0);
        let as_ = as_.as_slice();
        for (j, col) in dy.chunks_exact_mut(n).enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v += as_[i + n * j] + as_[j + n * i];
            }
        }
        for i in n / 2..n {
            dy[i + n * i] += self.w;
        }
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.switches.to_vec()
    }
    fn state_name(&self, i: usize) -> String {
        format!("observer Riccati S[{}, {}]", i % self.n, i / self.n)
    }
}

/// The first-order system (78) on the design's table run with a law, optionally on the estimate
/// of an observer: state `[x1]` or `[x1; x^]`.
struct LinearRun<'a> {
    d: &'a Design,
    law: &'a dyn ActuatorLaw,
    observer: Option<(&'a DMatrix<f64>, &'a [DMatrix<f64>])>,
    n: usize,
    u: Vec<f64>,
}

impl Dynamics for LinearRun<'_> {
    fn dim(&self) -> usize {
        self.n * if self.observer.is_some() { 2 } else { 1 }
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), DynamicsError> {
        let n = self.n;
        let (a, b, d) = interpolate(&self.d.times, &self.d.systems, t);
        let x = DVector::from_column_slice(&y[..n]);
        let vel = &self.d.sensors * &x;
        let est = if self.observer.is_some() {
            &y[n..]
        } else {
            &y[..n]
        };
        self.law.forces(
            &Measured {
                t,
                velocity: vel.as_slice(),
                state: est,
            },
            &mut self.u,
        );
        let u = DVector::from_column_slice(&self.u);
        let bu = &b * u;
        let dx = &a * &x + &bu + &d;
        dy[..n].copy_from_slice(dx.as_slice());
        if let Some((c, gains)) = self.observer {
            let xh = DVector::from_column_slice(est);
            let (k, k1, w) = bracket(&self.d.times, t);
            let l = &gains[k] * (1.0 - w) + &gains[k1] * w;
            let dxh = &a * &xh + &bu + &d + l * (c * (&x - &xh));
            dy[n..].copy_from_slice(dxh.as_slice());
        }
        Ok(())
    }
    /// The torque switches and the law's nodes (an LQR's gain table: the interpolated gains
    /// and the table's `A, B, d` are kinked there).
    fn breakpoints(&self) -> Vec<f64> {
        crate::law::merged_breakpoints(self.d.switches.clone(), self.law.breakpoints())
    }
    fn state_name(&self, i: usize) -> String {
        if i < self.n {
            format!("x1[{i}]")
        } else {
            format!("estimate x^[{}]", i - self.n)
        }
    }
}

/// Eigenvalues of `m` without the root's position perturbation `U_11` (rows and columns 0..3 of
/// each `n`-block), sorted by real part.
fn eigenvalues_without_u11(m: &DMatrix<f64>, n: usize) -> Vec<Complex<f64>> {
    let keep: Vec<usize> = (0..m.nrows()).filter(|i| i % n >= 3).collect();
    let r = DMatrix::from_fn(keep.len(), keep.len(), |i, j| m[(keep[i], keep[j])]);
    sorted(r.complex_eigenvalues().iter().copied().collect())
}

impl Design {
    /// Kalman-Bucy gains `L(t_k)` for the outputs `C` with noise variances `v` (see the module).
    pub fn observer_gains(
        &self,
        c: &DMatrix<f64>,
        v: &DVector<f64>,
        w: &ObserverWeights,
    ) -> Result<Vec<DMatrix<f64>>, DynamicsError> {
        let n = c.ncols();
        let v_inv = v.map(|x| 1.0 / x);
        let mut dual = Dual {
            switches: &self.switches,
            times: &self.times,
            sys: &self.systems,
            c,
            v_inv: v_inv.clone(),
            w: w.process,
            n,
            work: DualWork::new(n, c.nrows()),
        };
        let y0 = DMatrix::<f64>::identity(n, n) * w.initial;
        let (ut, idx) = unique(&self.times);
        let at = sample(
            &mut dual,
            y0.as_slice(),
            &ut,
            (1e-8, 1e-12 * w.initial),
            "the observer's Riccati integration",
        )?;
        let gains = idx
            .iter()
            .map(|&i| {
                let mut g = DMatrix::from_column_slice(n, n, &at[i]) * c.transpose();
                for (j, mut col) in g.column_iter_mut().enumerate() {
                    col *= v_inv[j];
                }
                g
            })
            .collect();
        Ok(gains)
    }

    /// The estimation error `e' = (A - L C) e` from `e0` on the grid.
    pub fn estimation_error(
        &self,
        c: &DMatrix<f64>,
        gains: &[DMatrix<f64>],
        e0: &DVector<f64>,
    ) -> Result<Vec<DVector<f64>>, DynamicsError> {
        // The error of an observer run with the law off: x1 from 0, the estimate from -e0.
        let off = crate::control::Lqr {
            enabled: false,
            ..self.law.clone()
        };
        let n = e0.len();
        let mut y0 = vec![0.0; 2 * n];
        for i in 0..n {
            y0[n + i] = -e0[i];
        }
        let (ut, idx) = unique(&self.times);
        let at = self.run_from(&off, Some((c, gains)), &y0, &ut)?;
        let out: Vec<&Vec<f64>> = idx.iter().map(|&i| &at[i]).collect();
        Ok(out
            .into_iter()
            .map(|y| DVector::from_fn(n, |i, _| y[i] - y[n + i]))
            .collect())
    }

    /// The first-order system (78) on the design's table from `x0`, the actuators driven by `law`
    /// (which reads the collocated velocities of `x1` and, as its state, `x1` itself or, with an
    /// observer `(C, L)`, the estimate started at `x_hat0`): the state `x1` (and the estimate)
    /// at `times`. The table's `A, B, d` are linear between grid points; the perturbed solution
    /// evaluates them exactly (the CLI compares the two).
    pub fn run_linear(
        &self,
        law: &dyn ActuatorLaw,
        observer: Option<(&DMatrix<f64>, &[DMatrix<f64>])>,
        x0: &DVector<f64>,
        x_hat0: &DVector<f64>,
        times: &[f64],
    ) -> Result<Vec<Vec<f64>>, DynamicsError> {
        let mut y0 = x0.as_slice().to_vec();
        if observer.is_some() {
            y0.extend(x_hat0.iter());
        }
        self.run_from(law, observer, &y0, times)
    }

    fn run_from(
        &self,
        law: &dyn ActuatorLaw,
        observer: Option<(&DMatrix<f64>, &[DMatrix<f64>])>,
        y0: &[f64],
        times: &[f64],
    ) -> Result<Vec<Vec<f64>>, DynamicsError> {
        let mut sys = LinearRun {
            d: self,
            law,
            observer,
            n: self.law.n_x,
            u: vec![0.0; self.law.n_u],
        };
        sample(
            &mut sys,
            y0,
            times,
            (1e-9, 1e-12),
            "the first-order run on the design's table",
        )
    }

    /// Strain plus kinetic energy of a first-order state (or error) at grid point `k`:
    /// `1/2 e^T (S + M_T(t_k)) e` (J).
    pub fn energy(&self, k: usize, e: &[f64]) -> f64 {
        let e = DVector::from_column_slice(e);
        0.5 * e.dot(&((&self.strain + &self.kinetic[k]) * &e))
    }

    /// Strain energy `1/2 x1^T S x1` (J).
    pub fn strain_energy(&self, x: &[f64]) -> f64 {
        let x = DVector::from_column_slice(&x[..self.strain.nrows()]);
        0.5 * x.dot(&(&self.strain * &x))
    }

    /// Largest entry of the columns of `U_11` in the rows of every other state at grid point `k`,
    /// relative to the largest entry of `A` (zero: the restriction to the rest is exact).
    pub fn u11_coupling(&self, k: usize) -> f64 {
        let a = &self.systems[k].a;
        let n = a.nrows();
        let mut m: f64 = 0.0;
        for i in 0..n {
            if i >= 3 {
                for j in 0..3 {
                    m = m.max(a[(i, j)].abs());
                }
            }
        }
        m / a.amax()
    }

    /// Eigenvalues of the frozen estimation error `A - L C` at grid point `k`, without `U_11`.
    pub fn observer_eigenvalues(
        &self,
        k: usize,
        c: &DMatrix<f64>,
        l: &DMatrix<f64>,
    ) -> Vec<Complex<f64>> {
        let m = &self.systems[k].a - l * c;
        eigenvalues_without_u11(&m, m.nrows())
    }

    /// Eigenvalues of the frozen output-feedback loop at grid point `k`, state `[x1; x^]`:
    /// `[[A, -B K], [L C, A - L C - B K]]`, without `U_11` (of both).
    pub fn output_feedback_eigenvalues(
        &self,
        k: usize,
        c: &DMatrix<f64>,
        l: &DMatrix<f64>,
    ) -> Vec<Complex<f64>> {
        let sys = &self.systems[k];
        let n = sys.a.nrows();
        let bk = &sys.b * self.gain(k);
        let lc = l * c;
        let mut m = DMatrix::zeros(2 * n, 2 * n);
        m.view_mut((0, 0), (n, n)).copy_from(&sys.a);
        m.view_mut((0, n), (n, n)).copy_from(&(-&bk));
        m.view_mut((n, 0), (n, n)).copy_from(&lc);
        m.view_mut((n, n), (n, n)).copy_from(&(&sys.a - &lc - &bk));
        eigenvalues_without_u11(&m, n)
    }
}

/// Splits the eigenvalues `ev` of a frozen loop into those it shares with the open loop `open`
/// on the imaginary axis (modes neither the gain nor the feedback moves: the unobservable or
/// uncontrollable motions of the whole system, `|Re| < 1e-8` and within `1e-6` relative of an
/// open-loop eigenvalue) and the rest; returns `(count unmoved, largest Re of the rest)`.
pub fn split_unmoved(ev: &[Complex<f64>], open: &[Complex<f64>]) -> (usize, f64) {
    let unmoved = |c: &Complex<f64>| {
        c.re.abs() < 1e-8
            && open
                .iter()
                .any(|o| (o - c).norm() <= 1e-6 * (1.0 + c.norm()))
    };
    let n = ev.iter().filter(|c| unmoved(c)).count();
    let worst = ev
        .iter()
        .filter(|c| !unmoved(c))
        .map(|c| c.re)
        .fold(f64::NEG_INFINITY, f64::max);
    (n, worst)
}

/// The observer report of `flexmb control`: the estimation error `err` (on the design's grid)
/// at `times` as its strain energy and its force error `|K e|`, the decay rate between them,
/// and at the frozen times `frozen` the eigenvalues of `A - L C` and of the output-feedback loop.
pub fn report(
    d: &Design,
    c: &DMatrix<f64>,
    gains: &[DMatrix<f64>],
    err: &[DVector<f64>],
    times: &[f64],
    frozen: &[f64],
) -> String {
    let mut s = String::new();
    let mut prev: Option<(f64, f64)> = None;
    for &t in times {
        let k = d.index(t);
        let u = d.strain_energy(err[k].as_slice());
        let f = (d.gain(k) * &err[k]).norm();
        let rate = prev
            .map(|(t0, u0)| {
                format!(
                    ", decay rate of its strain energy since {t0:.2} s {:.3} 1/s",
                    (u0 / u).ln() / (d.times[k] - t0)
                )
            })
            .unwrap_or_default();
        s += &format!(
            "observer, t = {:.2} s: estimation error strain energy {u:.4e} J, force error |K e| {f:.4e} N{rate}\n",
            d.times[k]
        );
        prev = Some((d.times[k], u));
    }
    for &t in frozen {
        let k = d.index(t);
        let n = d.systems[k].a.nrows();
        let open = eigenvalues_without_u11(&d.systems[k].a, n);
        let (n_obs, worst_obs) = split_unmoved(&d.observer_eigenvalues(k, c, &gains[k]), &open);
        let (n_of, worst_of) =
            split_unmoved(&d.output_feedback_eigenvalues(k, c, &gains[k]), &open);
        s += &format!(
            "frozen t = {:.2} s: A - L C (U_11 removed, exact: coupling {:.1e}): {n_obs} on the \
             imaginary axis where the open loop has them (unobservable), the rest Re <= {worst_obs:.4e}; \
             output-feedback loop: {n_of} unmoved, the rest Re <= {worst_of:.4e}\n",
            d.times[k],
            d.u11_coupling(k)
        );
    }
    s
}

/// Output feedback as a law with a state ([`ActuatorLaw::state_dim`]): the LQR of
/// `crate::control::lqr` on the estimate `x^` of the Kalman-Bucy observer above, run inside a solution
/// (the perturbed or the nonlinear one), whose state is then `[plant state; x^]`:
///
/// ```text
/// u   = sat(u_ff(t) - K(t) x^),
/// x^' = A(t) x^ + B(t) u + d(t) + L(t) (y - C x^),      y = C_p(t) (x - x_ref(t)).
/// ```
///
/// The observer's model `A, B, d` is the design's table (what a controller stores and runs),
/// interpolated as [`Design::run_linear`] interpolates it; `L` its Kalman-Bucy gains, `C` the
/// outputs of [`outputs`] on the first-order state. The sensors read the PLANT through `C_p`
/// and `x_ref`:
///
/// - perturbed solution: the plant's first-order state `x1` itself, `C_p = C`, `x_ref = 0`;
/// - nonlinear solution (no first-order state): the first-order quantities the sensors measure
///   are taken as those of the nonlinear deviation from the zero-order reference,
///   `x1 ~ E(t) (x - x_ref(t))` with the map `E` and reference of [`Design::nonlinear_law`]
///   (the same the nonlinear LQR reads), so `C_p(t) = C E(t)`, tabulated and interpolated. Its
///   velocity rows are the collocated velocities `d_i^T Phi_i p` of (87) (`E` is the identity
///   on the elastic rates in the free-joint form; the paper's form takes the least-squares tied
///   state), the attitude rows `beta_11 = D_10 (theta_1 - theta_1ref)`, the joint-angle rows
///   `Psi_p(L_pq) q_p` of the parent's elastic coordinates.
///
/// Without noise and with the estimate started on the true state the estimate stays on it up to
/// the difference between the table and the plant (none in the design's own first-order run).
/// Evaluation does not allocate (the rows are summed in place).
#[derive(Debug, Clone)]
pub struct OutputFeedback {
    /// The LQR on the first-order state (it reads the estimate).
    pub lqr: crate::control::Lqr,
    /// The observer's model: the design's grid and `A, B, d` there.
    pub times: Vec<f64>,
    pub systems: Vec<OpenLoop>,
    /// The outputs on the estimate, `C` (`n_y x n_x`).
    pub c: DMatrix<f64>,
    /// The Kalman-Bucy gains `L(t_k)` (`n_x x n_y`), one per grid time.
    pub gains: Vec<DMatrix<f64>>,
    /// `C_p`: one matrix (constant) or one per grid time (`n_y x` the plant's state).
    pub plant_outputs: Vec<DMatrix<f64>>,
    /// `x_ref(t_k)` in the plant's layout, or empty (zero).
    pub reference: Vec<DVector<f64>>,
    /// The initial estimate `x^(0)`.
    pub initial: DVector<f64>,
}

impl Design {
    /// The output feedback of this design on the perturbed solution of `fo`'s form, weights
    /// `w`, initial estimate `x_hat0`.
    pub fn output_feedback(
        &self,
        fo: &FirstOrder,
        w: &ObserverWeights,
        x_hat0: DVector<f64>,
    ) -> Result<OutputFeedback, DynamicsError> {
        let (c, v) = outputs(fo, w);
        let gains = self.observer_gains(&c, &v, w)?;
        Ok(OutputFeedback {
            lqr: self.law.clone(),
            times: self.times.clone(),
            systems: self.systems.clone(),
            plant_outputs: vec![c.clone()],
            c,
            gains,
            reference: Vec::new(),
            initial: x_hat0,
        })
    }

    /// The output feedback on the nonlinear solution: sensors `C E(t) (x - x_ref(t))` (see
    /// [`OutputFeedback`]).
    pub fn nonlinear_output_feedback(
        &self,
        fo: &mut FirstOrder,
        w: &ObserverWeights,
        x_hat0: DVector<f64>,
    ) -> Result<OutputFeedback, DynamicsError> {
        let mut of = self.output_feedback(fo, w, x_hat0)?;
        let maps = self.nonlinear_maps(fo)?;
        of.plant_outputs = maps.iter().map(|(e, _)| &of.c * e).collect();
        of.reference = maps.into_iter().map(|(_, xr)| xr).collect();
        Ok(of)
    }
}

impl ObserverWeights {
    /// The weights of a model's `[control.observer]` table.
    pub fn from_settings(s: &crate::model::ObserverSettings) -> ObserverWeights {
        ObserverWeights {
            process: s.process,
            velocity_noise: s.velocity_noise,
            angle_noise: s.angle_noise,
            initial: s.initial,
        }
    }
}

impl OutputFeedback {
    /// The estimate as the state the LQR reads.
    fn on_estimate<'a>(m: &Measured<'a>, z: &'a [f64]) -> Measured<'a> {
        Measured {
            t: m.t,
            velocity: m.velocity,
            state: z,
        }
    }

    /// Output `r` of the sensors on the plant's state `x` at grid weights `(k, k1, w)`.
    fn plant_output(&self, r: usize, x: &[f64], (k, k1, w): (usize, usize, f64)) -> f64 {
        let (p0, p1) = if self.plant_outputs.len() == 1 {
            (&self.plant_outputs[0], &self.plant_outputs[0])
        } else {
            (&self.plant_outputs[k], &self.plant_outputs[k1])
        };
        let mut y = 0.0;
        for (j, &xj) in x.iter().enumerate().take(p0.ncols()) {
            let dx = if self.reference.is_empty() {
                xj
            } else {
                xj - ((1.0 - w) * self.reference[k][j] + w * self.reference[k1][j])
            };
            y += ((1.0 - w) * p0[(r, j)] + w * p1[(r, j)]) * dx;
        }
        y
    }
}

impl ActuatorLaw for OutputFeedback {
    /// Without the estimate: the LQR on `m.state` taken as the estimate (the first-order state
    /// of the design's form; other states get no force).
    fn forces(&self, m: &Measured, out: &mut [f64]) {
        self.lqr.forces(m, out)
    }
    fn active(&self) -> bool {
        self.lqr.enabled
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.lqr.breakpoints()
    }
    fn state_dim(&self) -> usize {
        self.c.ncols()
    }
    fn initial_state(&self, z0: &mut [f64]) {
        z0.copy_from_slice(self.initial.as_slice());
    }
    /// `u = sat(u_ff - K x^)`.
    fn forces_with_state(&self, m: &Measured, z: &[f64], out: &mut [f64]) {
        self.lqr.forces(&OutputFeedback::on_estimate(m, z), out)
    }
    /// `x^' = A x^ + B u + d + L (y - C x^)`, `y` from `m.state` (see the type).
    fn state_rhs(&self, m: &Measured, z: &[f64], u: &[f64], dz: &mut [f64]) {
        let kw = bracket(&self.times, m.t);
        let (k, k1, w) = kw;
        let (w0, w1) = (1.0 - w, w);
        let (s0, s1) = (&self.systems[k], &self.systems[k1]);
        let n = z.len();
        let dz = &mut dz[..n];
        for (i, dzi) in dz.iter_mut().enumerate() {
            *dzi = w0 * s0.d[i] + w1 * s1.d[i];
        }
        // `A x^ + B u` with `A, B` linear between the table's nodes, column by column: nalgebra
        // stores columns contiguously, so each pass is one contiguous sweep of both nodes'
        // matrices (row by row it was a strided walk; 5.4 us of a 6.3 us rhs in `flexmb bench`).
        fn col(mat: &DMatrix<f64>, j: usize) -> &[f64] {
            let n = mat.nrows();
            &mat.as_slice()[j * n..(j + 1) * n]
        }
        let axpy2 = |dz: &mut [f64], c0: &[f64], c1: &[f64], v: f64| {
            let (v0, v1) = (w0 * v, w1 * v);
            for ((dzi, a0), a1) in dz.iter_mut().zip(c0).zip(c1) {
                *dzi += v0 * a0 + v1 * a1;
            }
        };
        for (j, &zj) in z.iter().enumerate() {
            axpy2(dz, col(&s0.a, j), col(&s1.a, j), zj);
        }
        for (j, &uj) in u.iter().enumerate() {
            axpy2(dz, col(&s0.b, j), col(&s1.b, j), uj);
        }
        let (l0, l1) = (&self.gains[k], &self.gains[k1]);
        for r in 0..self.c.nrows() {
            let mut innovation = self.plant_output(r, m.state, kw);
            for (j, &zj) in z.iter().enumerate() {
                innovation -= self.c[(r, j)] * zj;
            }
            axpy2(dz, col(l0, r), col(l1, r), innovation);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::lqr::tests::noise;

    /// `Dual::rhs` (in place, one `n^3` product) against the dual Riccati equation
    /// `S' = A S + S A^T - S C^T V^-1 C S + W` (`W` on the rates) with every product formed,
    /// as the rhs was written before it worked in place (`A S + S A^T - (C S)^T (V^-1 C S)`):
    /// the same bits, and within round-off of the textbook order `S C^T V^-1 C S`, on an `S` that
    /// is not quite symmetric, twice on other inputs (the second call runs on the work matrices
    /// the first one left).
    #[test]
    fn the_in_place_dual_riccati_rhs_is_the_equation() {
        let (n, m) = (8, 6);
        let sys: Vec<OpenLoop> = (0..2)
            .map(|k| OpenLoop {
                a: noise(n, n, 21 + k),
                b: DMatrix::zeros(n, 1),
                d: DVector::zeros(n),
            })
            .collect();
        let c = noise(m, n, 23);
        let v_inv = DVector::from_fn(m, |i, _| 1.0 + i as f64);
        let times = [0.0, 2.0];
        let mut dual = Dual {
            switches: &[],
            times: &times,
            sys: &sys,
            c: &c,
            v_inv: v_inv.clone(),
            w: 0.7,
            n,
            work: DualWork::new(n, m),
        };
        for (t, seed) in [(0.5, 25), (1.7, 35)] {
            let sym = noise(n, n, seed);
            let s_in = &sym * sym.transpose() + noise(n, n, seed + 1) * 1e-9;
            let mut dy = vec![f64::NAN; n * n];
            dual.rhs(t, s_in.as_slice(), &mut dy).unwrap();
            let a = &sys[0].a * (1.0 - t / 2.0) + &sys[1].a * (t / 2.0);
            let s = (&s_in + s_in.transpose()) * 0.5;
            let cs = &c * &s;
            let mut vcs = cs.clone();
            for (i, mut r) in vcs.row_iter_mut().enumerate() {
                r *= v_inv[i];
            }
            let mut before = &a * &s + &s * a.transpose() - cs.transpose() * vcs;
            let mut textbook = &a * &s + &s * a.transpose()
                - &s * c.transpose() * DMatrix::from_diagonal(&v_inv) * &c * &s;
            for i in n / 2..n {
                before[(i, i)] += 0.7;
                textbook[(i, i)] += 0.7;
            }
            assert!(before.iter().all(|v| v.is_finite()));
            assert_eq!(dy, before.as_slice(), "t = {t}");
            let worst = (0..n * n)
                .map(|i| (dy[i] - textbook[i]).abs())
                .fold(0.0f64, f64::max);
            assert!(
                worst < 1e-14 * textbook.amax(),
                "{worst} of {}",
                textbook.amax()
            );
        }
    }
}
