//! The zero-order problem: the rigid-body maneuver of the whole tree, eqs. (30)-(58), on the
//! generic path (nalgebra, sizes set at run time).
//!
//! [`ZeroOrder`] implements [`Dynamics`] for the state equation (57),
//! `x_dot = f(t, x)` with `x = [R_1, theta_1..theta_N, V_1, omega_1..omega_N]` (45a).
//! The zero-order forces are the torquers' (the actuators of eq. 87 feed back elastic velocities,
//! which are first order).

pub mod substructure;
pub mod synthesis;

use crate::dynamics::{Dynamics, DynamicsError, JacobianKind};
use crate::integrals::Integrals;
use crate::kinematics::{theta_dot, GimbalLock};
use crate::model::{profile_breakpoints, Model, Profile, SpinProfile};
use crate::scalar::{eps, lift3n, seeded, Dual, Lift, Scalar, DUAL_WIDTH};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
pub use substructure::Substructure0;
pub use synthesis::{dense_t0, Kinematics0, Layout0, Tree};

/// Full state of one body at one instant (body axes for V and omega).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Inertial position of the body-axes origin (m).
    pub r: Vector3<f64>,
    /// 1-2-3 angles (rad).
    pub theta: Vector3<f64>,
    /// Body-axes velocity of the origin (m/s).
    pub v: Vector3<f64>,
    /// Body-axes angular velocity (rad/s).
    pub omega: Vector3<f64>,
    /// Direction cosines `C_s` (inertial to body).
    pub c: Matrix3<f64>,
}

/// Working memory of one evaluation of (57) in scalar `T`: the kinematics (43)-(45), the
/// V-row blocks of `T_s0`, and the projected `T^T M T`, `T^T [..]`.
#[derive(Debug, Clone)]
pub struct Work0<T: Scalar = f64> {
    /// The kinematics at the state of the last evaluation.
    pub kin: Kinematics0<T>,
    blocks: Vec<(usize, Matrix3<T>)>,
    /// `T^T M T` of the last evaluation, held velocities replaced by identity rows.
    pub a_dyn: DMatrix<T>,
    /// `T^T [C x^u + B f - M T_dot x]` of the last evaluation, 0 (or the prescribed
    /// acceleration) at the held velocities.
    pub b_dyn: DVector<T>,
}

impl<T: Scalar> Work0<T> {
    /// Working memory for a tree of `n` bodies.
    pub fn new(n: usize) -> Self {
        let np = Layout0 { n_bodies: n }.n_pos();
        Work0 {
            kin: Kinematics0::new(n),
            blocks: Vec::with_capacity(n + 1),
            a_dyn: DMatrix::zeros(np, np),
            b_dyn: DVector::zeros(np),
        }
    }
}

/// The equations (57) of a scene: its tree, its bodies' zero-order data and its torquers' axes,
/// with the model's numbers in `N` (`f64` on the generic path; the build-time generator's
/// symbolic scalar when it traces [`Equations0::system`] into generated code, whose inputs the
/// numbers then are, in the order of [`Equations0::map_numbers`]), and the velocities the scene
/// holds.
#[derive(Debug, Clone)]
pub struct Equations0<N: Scalar = f64> {
    pub tree: Tree<N>,
    pub subs: Vec<Substructure0<N>>,
    /// `(body, unit axis in body axes)` of each torquer: input `tau_i` is the moment
    /// `axis_i tau_i` on that body.
    pub torquers: Vec<(usize, Vector3<N>)>,
    /// A fixed root (`fixed = true`) or a prescribed root rotation (`[[prescribed]]`): the
    /// root's `V_1` and `omega_1` are held (indices in the dynamic block), at zero or, for a
    /// prescribed rotation, `omega_1.z` with the profile's acceleration; as the nonlinear
    /// solution holds them (`Nonlinear::locked`).
    pub held: Vec<usize>,
    /// The held velocity a prescribed rotation drives: its acceleration is the last `tau`.
    pub prescribed: Option<usize>,
    /// The uniform gravity field `g` (m/s^2, inertial axes): the force `m_s C_s g` and the
    /// moment `S_s0 x C_s g` about the origin on every body.
    pub gravity: Vector3<N>,
    /// Whether the model has gravity (structural): without it the equations skip its loads.
    pub gravity_on: bool,
}

impl<N: Scalar> Equations0<N> {
    /// Inputs `tau` of [`Self::system`]: one torque per torquer, then the prescribed
    /// acceleration if there is one.
    pub fn n_tau(&self) -> usize {
        self.torquers.len() + usize::from(self.prescribed.is_some())
    }

    /// The same equations with every number of the model mapped by `f`, in one fixed order:
    /// each body's mass, `S_s0` and `J_s0` (column-major), then each body's hinge point, then
    /// each torquer's axis, then gravity. The generated code takes the numbers in this order
    /// (`flexmb_runtime::generated::Scene` fills them from the model).
    pub fn map_numbers<M: Scalar>(&self, mut f: impl FnMut(N) -> M) -> Equations0<M> {
        let subs = self.subs.iter().map(|s| s.map_numbers(&mut f)).collect();
        let tree = self.tree.map_numbers(&mut f);
        let torquers = (self.torquers.iter())
            .map(|(b, a)| (*b, a.map(&mut f)))
            .collect();
        let gravity = self.gravity.map(&mut f);
        Equations0 {
            tree,
            subs,
            torquers,
            held: self.held.clone(),
            prescribed: self.prescribed,
            gravity,
            gravity_on: self.gravity_on,
        }
    }

    /// Eq. (57) short of its solve, in scalar `T`: the kinematic rows (31) into
    /// `kin_rows[..3 + 3N]` (`R_dot_1`, `theta_dot_s`) and `T^T M T`, `T^T [C x^u + B f -
    /// M T_dot x]` into `work.a_dyn`, `work.b_dyn`, at the state `x` for the inputs `tau`
    /// ([`Self::n_tau`]); the held velocities get identity rows and their known accelerations.
    /// `Err((s, _))`: body `s` is at `theta_2 = +-90 deg` (not checked when `T::TRACED`).
    pub fn system<T: Lift<N>>(
        &self,
        x: &[T],
        tau: &[T],
        kin_rows: &mut [T],
        work: &mut Work0<T>,
    ) -> Result<(), (usize, GimbalLock)> {
        let n = self.tree.len();
        let lay = Layout0 { n_bodies: n };
        let Work0 {
            kin,
            blocks,
            a_dyn,
            b_dyn,
        } = work;
        kin.update(&self.tree, x);
        a_dyn.fill(T::zero());
        b_dyn.fill(T::zero());
        // Torquer moments on each body (body axes, N m): eqs. (25)-(26) for a torque.
        let mut moments = vec![Vector3::<T>::zeros(); n];
        for ((body, axis), &t) in self.torquers.iter().zip(tau) {
            moments[*body] += lift3n::<N, T>(axis) * t;
        }
        let off = lay.v1();
        let gravity = lift3n::<N, T>(&self.gravity);
        for s in 0..n {
            let sub = &self.subs[s];
            let (v, w) = (kin.v[s], kin.omega[s]);
            // Kinematic rows (31): theta_dot_s = D_s^-1 omega_s.
            let th = theta_dot(&kin.theta[s], &w).map_err(|g| (s, g))?;
            kin_rows[lay.theta(s)..lay.theta(s) + 3].copy_from_slice(th.as_slice());
            // Gravity in body axes, g_s = C_s g: the force m_s g_s at the centre of mass.
            let (force, moment) = if self.gravity_on {
                let g_s = kin.c[s] * gravity;
                let force = g_s * T::num(sub.mass);
                (force, moments[s] + lift3n::<N, T>(&sub.s0).cross(&g_s))
            } else {
                (Vector3::zeros(), moments[s])
            };
            // Dynamic rows (30), minus M_s T_dot_s x (eq. 56); e has no dynamic rows.
            let mut a = sub.dynamic_rhs(&v, &w, &force, &moment);
            let tdx = kin.t_dot_x_v[s];
            let mm = sub.mass_matrix.map(T::num);
            a -= mm.fixed_view::<6, 3>(0, 0) * tdx;
            // Dynamic columns of T_s: the V-row blocks `C_s1 U_s` and the identity at omega_s.
            kin.v_row_blocks_root(&self.tree, s, blocks);
            let ws_col = lay.omega(s) - off;
            let cs1 = kin.c[s] * kin.c[0].transpose();
            let m = T::num(sub.mass);
            let m_vw = cs1.transpose() * mm.fixed_view::<3, 3>(0, 3);
            let m_wv = mm.fixed_view::<3, 3>(3, 0) * cs1;
            let m_ww = mm.fixed_view::<3, 3>(3, 3);
            let a_v = cs1.transpose() * a.fixed_rows::<3>(0);
            let a_w = a.fixed_rows::<3>(3);
            // T_s^T M_s T_s and T_s^T a_s, block by block, with M_s's V block m I and
            // C_s1^T C_s1 = I: m U_i^T U_j, U_i^T C_s1^T M_vw, M_wv C_s1 U_i, U_i^T C_s1^T a_V.
            for (ci, ui) in blocks.iter() {
                let i = ci - off;
                let uit = ui.transpose();
                for (cj, uj) in blocks.iter() {
                    let j = cj - off;
                    let mut blk = a_dyn.fixed_view_mut::<3, 3>(i, j);
                    blk += uit * uj * m;
                }
                let mut blk = a_dyn.fixed_view_mut::<3, 3>(i, ws_col);
                blk += uit * m_vw;
                let mut blk = a_dyn.fixed_view_mut::<3, 3>(ws_col, i);
                blk += m_wv * ui;
                let mut bb = b_dyn.fixed_rows_mut::<3>(i);
                bb += uit * a_v;
            }
            let mut blk = a_dyn.fixed_view_mut::<3, 3>(ws_col, ws_col);
            blk += m_ww;
            let mut bb = b_dyn.fixed_rows_mut::<3>(ws_col);
            bb += a_w;
        }
        if !self.held.is_empty() {
            let known: Vec<(usize, T)> = self
                .prescribed
                .map(|i| (i, tau[self.torquers.len()]))
                .into_iter()
                .collect();
            crate::nonlinear::spin::hold(a_dyn, b_dyn, &self.held, &known);
        }
        // The R rows of every body project onto R_1 through T^T, each adding
        // C_s^T V_s - e_dot_s = C_1^T V_1 (eqs. 43b, 45b): the root's term.
        let r_dot = kin.c[0].transpose() * kin.v[0];
        kin_rows[lay.r1()..lay.r1() + 3].copy_from_slice(r_dot.as_slice());
        Ok(())
    }
}

/// The zero-order system of a model: its equations, the torquers' profiles, and working
/// memory sized once.
#[derive(Debug, Clone)]
pub struct ZeroOrder {
    pub names: Vec<String>,
    /// The equations (57) with the model's numbers.
    pub eqs: Equations0,
    /// Each torquer's profile (the same order as `eqs.torquers`).
    profiles: Vec<Profile>,
    layout: Layout0,
    /// Midpoint of the current integration segment: inputs are evaluated on its piece.
    segment_mid: Option<f64>,
    breakpoints: Vec<f64>,
    // Working memory of the `f64` right-hand side (sized once in `new`; taken out during an
    // evaluation).
    work: Option<Work0<f64>>,
    /// A prescribed root rotation's profile (its velocity is `eqs.prescribed`).
    rotation: Option<SpinProfile>,
}

impl Equations0 {
    /// The equations (57) of `model` (eqs. 30-34 per body, the tree for 42-58).
    pub fn new(model: &Model) -> Equations0 {
        let tree = Tree::new(
            model.bodies.iter().map(|b| b.parent).collect(),
            model.bodies.iter().map(|b| b.hinge).collect(),
        );
        let subs = model
            .bodies
            .iter()
            .map(|b| Substructure0::new(&Integrals::of_body(b)))
            .collect();
        let torquers = (model.torquers.iter()).map(|t| (t.body, t.axis)).collect();
        let layout = Layout0 {
            n_bodies: model.bodies.len(),
        };
        let w0 = layout.omega(0) - layout.v1();
        let held = if model.root_held() {
            vec![0, 1, 2, w0, w0 + 1, w0 + 2]
        } else {
            Vec::new()
        };
        Equations0 {
            tree,
            subs,
            torquers,
            held,
            prescribed: model.prescribed.as_ref().map(|_| w0 + 2),
            gravity: model.simulation.gravity,
            gravity_on: model.simulation.gravity != Vector3::zeros(),
        }
    }
}

impl ZeroOrder {
    /// Builds the zero-order system of `model` (eqs. 30-34 per body, the tree for 42-58).
    pub fn new(model: &Model) -> ZeroOrder {
        let n = model.bodies.len();
        let profiles: Vec<Profile> = model.torquers.iter().map(|t| t.profile.clone()).collect();
        let rotation = model.prescribed.as_ref().map(|pr| pr.rotation.clone());
        let breakpoints = profile_breakpoints(profiles.iter(), rotation.as_ref());
        ZeroOrder {
            names: model.bodies.iter().map(|b| b.name.clone()).collect(),
            eqs: Equations0::new(model),
            profiles,
            layout: Layout0 { n_bodies: n },
            segment_mid: None,
            breakpoints,
            work: Some(Work0::new(n)),
            rotation,
        }
    }

    pub fn layout(&self) -> Layout0 {
        self.layout
    }

    /// Unit axis (body axes) of torquer `i`.
    pub fn torquer_axis(&self, i: usize) -> Vector3<f64> {
        self.eqs.torquers[i].1
    }

    /// Replaces the profile of torquer `i` (index into `Model::torquers`), with its breakpoints;
    /// the maneuver design shoots with one system this way.
    pub fn set_profile(&mut self, i: usize, profile: Profile) {
        self.profiles[i] = profile;
        // A prescribed rotation's breakpoints stay (as in `new`).
        self.breakpoints = profile_breakpoints(self.profiles.iter(), self.rotation.as_ref());
    }

    /// The initial independent state from the model's `initial` tables.
    pub fn initial_state(model: &Model) -> DVector<f64> {
        let lay = Layout0 {
            n_bodies: model.bodies.len(),
        };
        let mut x = DVector::zeros(lay.dim());
        let root = &model.bodies[0].initial;
        x.fixed_rows_mut::<3>(lay.r1()).copy_from(&root.position);
        x.fixed_rows_mut::<3>(lay.v1()).copy_from(&root.velocity);
        for (s, b) in model.bodies.iter().enumerate() {
            x.fixed_rows_mut::<3>(lay.theta(s))
                .copy_from(&b.initial.theta);
            x.fixed_rows_mut::<3>(lay.omega(s))
                .copy_from(&b.initial.omega);
        }
        if model.bodies[0].fixed {
            // Held at rest, as in `Nonlinear::initial_state`; a prescribed rotation still spins
            // at its rate.
            x.fixed_rows_mut::<3>(lay.v1()).fill(0.0);
            x.fixed_rows_mut::<3>(lay.omega(0)).fill(0.0);
            if let Some(pr) = &model.prescribed {
                x[lay.omega(0) + 2] = pr.rotation.rate(0.0);
            }
        }
        x
    }

    fn input_time(&self, t: f64) -> f64 {
        self.segment_mid.unwrap_or(t)
    }

    /// The inputs `tau` of [`Equations0::system`] at `t`: each torquer's torque (N m), then a
    /// prescribed rotation's acceleration (rad/s^2), on the current segment's piece.
    pub fn tau(&self, t: f64) -> Vec<f64> {
        let t_ref = self.input_time(t);
        let mut tau: Vec<f64> = (self.profiles.iter())
            .map(|p| p.value_on_piece(t, t_ref))
            .collect();
        tau.extend(self.rotation.iter().map(|r| r.acceleration(t, t_ref)));
        tau
    }

    /// States of all bodies, `x^u = T_0 x^c + e_0` (eq. 55).
    pub fn body_states(&self, x: &[f64]) -> Vec<BodyState> {
        let mut k = Kinematics0::new(self.eqs.tree.len());
        k.update(&self.eqs.tree, x);
        (0..self.eqs.tree.len())
            .map(|s| BodyState {
                r: k.r[s],
                theta: k.theta[s],
                v: k.v[s],
                omega: k.omega[s],
                c: k.c[s],
            })
            .collect()
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.eqs.subs.iter().map(|s| s.mass).sum()
    }

    /// Inertial position of the system's centre of mass (m).
    pub fn center_of_mass(&self, x: &[f64]) -> Vector3<f64> {
        let st = self.body_states(x);
        let mut acc = Vector3::zeros();
        for (b, sub) in st.iter().zip(&self.eqs.subs) {
            acc += sub.mass * b.r + b.c.transpose() * sub.s0;
        }
        acc / self.total_mass()
    }

    /// Total linear momentum, inertial components (kg m/s).
    pub fn linear_momentum(&self, x: &[f64]) -> Vector3<f64> {
        self.body_states(x)
            .iter()
            .zip(&self.eqs.subs)
            .map(|(b, sub)| b.c.transpose() * sub.momenta(&b.v, &b.omega).0)
            .sum()
    }

    /// Total angular momentum about the inertial point `about`, inertial components (kg m^2/s).
    pub fn angular_momentum(&self, x: &[f64], about: &Vector3<f64>) -> Vector3<f64> {
        self.body_states(x)
            .iter()
            .zip(&self.eqs.subs)
            .map(|(b, sub)| {
                let (p, h) = sub.momenta(&b.v, &b.omega);
                (b.r - about).cross(&(b.c.transpose() * p)) + b.c.transpose() * h
            })
            .sum()
    }

    /// Total kinetic energy (J).
    pub fn kinetic_energy(&self, x: &[f64]) -> f64 {
        self.body_states(x)
            .iter()
            .zip(&self.eqs.subs)
            .map(|(b, sub)| sub.kinetic_energy(&b.v, &b.omega))
            .sum()
    }

    /// Sum of the torquers' torques at `t`, inertial components (N m).
    pub fn applied_torque_inertial(&self, t: f64, x: &[f64]) -> Vector3<f64> {
        let st = self.body_states(x);
        (self.eqs.torquers.iter().zip(&self.profiles))
            .map(|((body, axis), p)| st[*body].c.transpose() * axis * p.value(t))
            .sum()
    }

    /// Power of the torquers at `t` (W): `sum M . omega`.
    pub fn torque_power(&self, t: f64, x: &[f64]) -> f64 {
        let st = self.body_states(x);
        (self.eqs.torquers.iter().zip(&self.profiles))
            .map(|((body, axis), p)| (axis * p.value(t)).dot(&st[*body].omega))
            .sum()
    }

    fn err(&self, t: f64, message: String) -> DynamicsError {
        DynamicsError { t, message }
    }
}

impl ZeroOrder {
    /// Eq. (57) in scalar `T`, `x_dot = (T^T M T)^-1 T^T [C x^u + B f - M (T_dot x + e_dot)]`,
    /// into `dx`, with the working memory `w` (its kinematics are left at `x`): the torquers'
    /// torques and a prescribed acceleration at `t` as `tau`, [`Equations0::system`], then the
    /// solve. Written once for the `f64` right-hand side and the dual numbers of the perturbed
    /// solution's Jacobian.
    fn assemble<T: Scalar>(
        &self,
        t: f64,
        x: &[T],
        dx: &mut [T],
        work: &mut Work0<T>,
    ) -> Result<(), DynamicsError> {
        let lay = self.layout;
        let off = lay.v1();
        let tau = self.tau(t);
        let tau: Vec<T> = tau.iter().map(|&v| T::c(v)).collect();
        self.eqs
            .system(x, &tau, dx, work)
            .map_err(|(s, g)| self.err(t, g.message(&self.names[s])))?;
        let Work0 { a_dyn, b_dyn, .. } = work;
        // NOTE: T^T M T is symmetric positive definite for positive masses and inertias; the
        // Cholesky factorization fails only for a degenerate model, which validation rejects.
        // On dual numbers the factor carries the derivative of the solve,
        // d(A^-1 b) = A^-1 (db - dA A^-1 b), exactly.
        let chol = a_dyn.clone().cholesky().ok_or_else(|| {
            self.err(
                t,
                "the system mass matrix T^T M T is not positive definite".into(),
            )
        })?;
        let sol = chol.solve(b_dyn);
        dx[off..off + lay.n_pos()].copy_from_slice(sol.as_slice());
        Ok(())
    }

    /// Eq. (57) in scalar `T` at `(t, x)` with fresh working memory, whose kinematics (at `x`)
    /// it returns: the zero-order data of the perturbed solution and its Jacobian's columns.
    pub fn eval<T: Scalar>(
        &mut self,
        t: f64,
        x: &[T],
        dx: &mut [T],
    ) -> Result<Work0<T>, DynamicsError> {
        let mut work = Work0::new(self.eqs.tree.len());
        self.assemble(t, x, dx, &mut work)?;
        Ok(work)
    }
}

impl Dynamics for ZeroOrder {
    fn dim(&self) -> usize {
        self.layout.dim()
    }

    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.segment_mid = Some(0.5 * (t_start + t_end));
    }

    /// Eq. (57): `x_dot = (T^T M T)^-1 T^T [C x^u + B f - M (T_dot x + e_dot)]`
    /// ([`ZeroOrder::assemble`] on `f64`, with the working memory sized once).
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let mut work = self
            .work
            .take()
            .unwrap_or_else(|| Work0::new(self.eqs.tree.len()));
        let out = self.assemble(t, x, dx, &mut work);
        self.work = Some(work);
        out
    }

    /// `d x_dot / dx` of eq. (57), exactly: [`ZeroOrder::assemble`] on dual numbers seeded in
    /// `x`, [`DUAL_WIDTH`] columns per pass (the torquers depend on time only).
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        let n = x.len();
        let mut dx = vec![Dual::from_re(0.0); n];
        for j0 in (0..n).step_by(DUAL_WIDTH) {
            self.eval(t, &seeded(x, j0), &mut dx)?;
            for k in 0..DUAL_WIDTH.min(n - j0) {
                for (i, v) in dx.iter().enumerate() {
                    jac[i * n + j0 + k] = eps(v, k);
                }
            }
        }
        Ok(true)
    }

    fn jacobian_kind(&self) -> JacobianKind {
        JacobianKind::DualNumbers
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }

    fn attitude_angles(&self) -> Vec<(String, usize)> {
        (self.names.iter().enumerate())
            .map(|(s, name)| (name.clone(), self.layout.theta(s) + 1))
            .collect()
    }

    fn state_name(&self, i: usize) -> String {
        let lay = self.layout;
        let ax = ["x", "y", "z"];
        let np = lay.n_pos();
        let (vel, j) = if i >= np { (true, i - np) } else { (false, i) };
        if j < 3 {
            let q = if vel { "V" } else { "R" };
            return format!("{}.{}.{}", self.names[0], q, ax[j]);
        }
        let s = (j - 3) / 3;
        let k = (j - 3) % 3;
        if vel {
            format!("{}.omega.{}", self.names[s], ax[k])
        } else {
            format!("{}.theta.{}", self.names[s], k + 1)
        }
    }
}
