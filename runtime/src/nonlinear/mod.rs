//! The full nonlinear model: the substructure equations (18)-(19) with every term of (13)
//! ([`substructure`]), generalized forces from torquers and point actuators (eqs. 25-28), and the
//! recursive kinematical synthesis with free (spherical) hinges and the parent's elastic
//! displacement at the hinge:
//!
//! ```text
//! R_q = R_p + C_p^T (L_pq + Phi_pq q_p)
//! V_q = C_qp [V_p - (L_pq + Phi_pq q_p)~ w_p + Phi_pq p_p]          (the exact form of 42c)
//! ```
//!
//! This is the reference the perturbation (zero- plus first-order) solution is measured against.
//! State: `x = [R_1, theta_1..N, q_1..N, V_1, omega_1..N, p_1..N]` (positions, then velocities
//! `v`). Every body's `nu_s = [V_s; omega_s; p_s] = T_s(x) v`; the equations are projected with
//! `T^T`: `(sum T_s^T Mass_s T_s) v_dot = sum T_s^T (rhs_s - Mass_s a_s)`, `a_s = T_dot_s v`.

pub mod spin;
pub mod substructure;

use crate::dynamics::{Dynamics, DynamicsError, JacobianKind};
use crate::integrals::Integrals;
use crate::kinematics::{direction_cosines, skew, theta_dot};
use crate::law::{ActuatorLaw, Feedback, Measured};
use crate::model::{BodyKind, Model, Profile, SpinProfile};
use crate::output::{BodySnapshot, Snapshots};
use crate::scalar::{eps, lift3n, seeded, v3, Dual, Lift, Scalar, DUAL_WIDTH};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Vector3};
use std::sync::Arc;
pub use substructure::{Inertia, Substructure};

/// Index layout of the nonlinear state.
#[derive(Debug, Clone)]
pub struct Layout {
    pub n_bodies: usize,
    /// Elastic coordinates per body.
    pub n_q: Vec<usize>,
    /// Offset of body s's coordinates within the q (and p) block.
    pub q_off: Vec<usize>,
}

impl Layout {
    pub fn new(n_q: Vec<usize>) -> Layout {
        let mut q_off = Vec::with_capacity(n_q.len());
        let mut acc = 0;
        for &n in &n_q {
            q_off.push(acc);
            acc += n;
        }
        Layout {
            n_bodies: n_q.len(),
            n_q,
            q_off,
        }
    }
    pub fn n_q_total(&self) -> usize {
        self.n_q.iter().sum()
    }
    /// Number of position coordinates (= number of velocities) `3 + 3N + sum n_q`.
    pub fn n_pos(&self) -> usize {
        3 + 3 * self.n_bodies + self.n_q_total()
    }
    pub fn dim(&self) -> usize {
        2 * self.n_pos()
    }
    pub fn theta(&self, s: usize) -> usize {
        3 + 3 * s
    }
    pub fn q(&self, s: usize) -> usize {
        3 + 3 * self.n_bodies + self.q_off[s]
    }
    /// Velocity-block indices (relative to the start of `v`).
    pub fn v_omega(&self, s: usize) -> usize {
        3 + 3 * s
    }
    pub fn v_p(&self, s: usize) -> usize {
        3 + 3 * self.n_bodies + self.q_off[s]
    }
}

/// A point load's data, resolved once.
#[derive(Debug, Clone)]
pub struct PointLoad<N: Scalar = f64> {
    pub body: usize,
    pub point: Vector3<N>,
    /// Unit direction (actuator force) or axis (torquer).
    pub dir: Vector3<N>,
    /// `Phi(r)` (actuators) or `Psi(r)` (torquers), 3 x n_q of the body.
    pub shape: DMatrix<N>,
}

impl<N: Scalar> PointLoad<N> {
    /// The same load with its numbers mapped by `f`: `point`, `dir`, `shape` (column-major).
    fn map_numbers<M: Scalar>(&self, f: &mut impl FnMut(N) -> M) -> PointLoad<M> {
        PointLoad {
            body: self.body,
            point: self.point.map(&mut *f),
            dir: self.dir.map(&mut *f),
            shape: self.shape.map(&mut *f),
        }
    }
}

/// Per-evaluation kinematics of every body, in scalar `T` (`f64`, or dual numbers for the
/// Jacobian).
#[derive(Debug, Clone)]
pub struct KinematicsNl<T: Scalar = f64> {
    pub c: Vec<Matrix3<T>>,
    pub r: Vec<Vector3<T>>,
    pub v: Vec<Vector3<T>>,
    pub omega: Vec<Vector3<T>>,
    /// V rows of `T_s` (3 x n_vel): `c_rel[s] u_v[s]`.
    pub t_v: Vec<Matrix3xX<T>>,
    /// `C_sp`, the rotation from the parent's axes to the body's (`None` for the root).
    pub c_rel: Vec<Option<Matrix3<T>>>,
    /// The V rows of `T_s` in the parent's axes (the root's own for the root): `T_s = C_sp U_s`,
    /// so that the projection can use `C_sp^T C_sp = I` exactly ([`Nonlinear::system`]).
    pub u_v: Vec<Matrix3xX<T>>,
    /// V rows of `T_dot_s v`.
    pub a_v: Vec<Vector3<T>>,
}

/// The full nonlinear system of a model, its numbers (the bodies' integrals, hinge points, the
/// shape functions at hinges and load points, the loads' points and directions) in `N`: `f64`
/// on the generic path; the build-time generator's symbolic scalar when it traces
/// [`Nonlinear::system_at_loads`] with the model's numbers as inputs
/// ([`Nonlinear::map_numbers`]).
#[derive(Debug, Clone)]
pub struct Nonlinear<N: Scalar = f64> {
    pub names: Vec<String>,
    pub layout: Layout,
    pub subs: Vec<Substructure<N>>,
    pub parent: Vec<Option<usize>>,
    pub hinge: Vec<Vector3<N>>,
    /// `Phi_p(L_pq)` for every child q (3 x n_q of the parent); empty for the root.
    pub phi_hinge: Vec<DMatrix<N>>,
    /// `Psi_p(L_pq)`, the parent's elastic rotation at the hinge of every child q (3 x n_q of
    /// the parent; empty for the root): the tied first-order form's constraint (59),
    /// [`Nonlinear::tied_to_free`].
    pub psi_hinge: Vec<DMatrix<N>>,
    /// Body-axes point of each body's far end and `Phi` there.
    pub tip: Vec<(Vector3<f64>, DMatrix<f64>)>,
    /// `(index into q, beam length (m), body)` of every elastic coordinate of a beam (rigid
    /// bodies have none), in layout order: a coordinate larger than its beam stops the run (see
    /// [`Nonlinear::check_deflections`], which checks them in one flat loop per right-hand side).
    deflection_bounds: Vec<(usize, f64, usize)>,
    root_fixed: bool,
    /// Velocity indices held at zero (a fixed root; the out-of-plane velocities of a planar
    /// scene, see [`Model::is_planar`]).
    pub locked: Vec<usize>,
    pub torquers: Vec<(PointLoad<N>, Profile)>,
    pub actuators: Vec<PointLoad<N>>,
    pub feedback: Feedback,
    /// A prescribed root rotation (`[[prescribed]]`): the velocity index of the root's
    /// `omega.z` and its profile; the root's `V_1` and `omega_1` are in [`Self::locked`], and
    /// `omega_1.z` is driven by the profile's acceleration (see [`Self::held_accelerations`]).
    pub prescribed: Option<(usize, SpinProfile)>,
    /// `[simulation] geometric_stiffening`: the beams' centrifugal stiffness `K_g(omega)`
    /// ([`Integrals::k_geometric`]) is added to their elastic equations.
    pub stiffening: bool,
    /// `[simulation] gravity` (m/s^2, inertial axes): on every body the loads of `dm C_s g`
    /// over its deformed mass, `F = m g_s`, `M = S(q) x g_s`, `Q = Phibar^T g_s` with `g_s =
    /// C_s g` ([`Self::gravity_loads`]).
    pub gravity: Vector3<N>,
    /// Whether the model has gravity (structural, as `stiffening`): without it the equations
    /// skip its loads.
    pub gravity_on: bool,
    /// Stop a run whose frozen-rate effective stiffness goes indefinite (default on; see
    /// [`Self::check_spin_stiffness`]). Off only to watch the unbounded response.
    pub stiffness_check: bool,
    /// First clamped bending frequency of each beam (rad/s), for messages.
    pub first_frequency: Vec<Option<f64>>,
    /// The actuators' control law (default: `feedback`); it reads the nonlinear state.
    pub law: Arc<dyn ActuatorLaw>,
    segment_mid: Option<f64>,
    breakpoints: Vec<f64>,
}

/// `Phi` and `Psi` (3 x n_q) of `body` at `point` (body axes): a beam's functions at `xi = x /
/// length`, a modal body's node there (the validator puts every point of one on a node), none
/// (3 x 0) on a rigid body.
pub fn shapes_at(
    model: &Model,
    integrals: &Integrals,
    body: usize,
    point: &Vector3<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    match &model.bodies[body].kind {
        BodyKind::Beam(b) => {
            let xi = point.x / b.length;
            (integrals.phi_at(xi), integrals.psi_at(xi))
        }
        BodyKind::Modal(_) => integrals.at_node(point).unwrap_or_else(|| {
            let n = integrals.n_q;
            (DMatrix::zeros(3, n), DMatrix::zeros(3, n))
        }),
        BodyKind::Rigid(_) => (DMatrix::zeros(3, 0), DMatrix::zeros(3, 0)),
    }
}

impl Nonlinear {
    pub fn new(model: &Model) -> Nonlinear {
        let integrals: Vec<Integrals> = model.bodies.iter().map(Integrals::of_body).collect();
        let layout = Layout::new(integrals.iter().map(|i| i.n_q).collect());
        // `Phi_p` and `Psi_p` of every body's parent at its hinge; 3 x 0 for the root.
        let (phi_hinge, psi_hinge): (Vec<_>, Vec<_>) = (model.bodies.iter())
            .map(|b| match b.parent {
                Some(p) => shapes_at(model, &integrals[p], p, &b.hinge),
                None => (DMatrix::zeros(3, 0), DMatrix::zeros(3, 0)),
            })
            .unzip();
        let tip = model
            .bodies
            .iter()
            .zip(&integrals)
            .map(|(b, ig)| match &b.kind {
                BodyKind::Beam(bm) => (
                    Vector3::new(bm.xi[1] * bm.length, 0.0, 0.0),
                    ig.phi_at(bm.xi[1]),
                ),
                BodyKind::Rigid(r) => (r.center_of_mass, DMatrix::zeros(3, 0)),
                BodyKind::Modal(m) => (m.nodes[m.tip].position, ig.nodes[m.tip].1.clone()),
            })
            .collect();
        let torquers = model
            .torquers
            .iter()
            .map(|t| {
                (
                    PointLoad {
                        body: t.body,
                        point: t.point,
                        dir: t.axis,
                        shape: shapes_at(model, &integrals[t.body], t.body, &t.point).1,
                    },
                    t.profile.clone(),
                )
            })
            .collect();
        let actuators = model
            .actuators
            .iter()
            .map(|a| PointLoad {
                body: a.body,
                point: a.point,
                dir: a.direction,
                shape: shapes_at(model, &integrals[a.body], a.body, &a.point).0,
            })
            .collect();
        let breakpoints = crate::model::profile_breakpoints(
            model.torquers.iter().map(|t| &t.profile),
            model.prescribed.as_ref().map(|pr| &pr.rotation),
        );
        let mut locked = Vec::new();
        if model.root_held() {
            locked.extend([
                0,
                1,
                2,
                layout.v_omega(0),
                layout.v_omega(0) + 1,
                layout.v_omega(0) + 2,
            ]);
        }
        if model.is_planar() {
            // NOTE: exact, not an approximation: on the plane these accelerations vanish. Holding
            // them removes the parasitic out-of-plane modes (a beam's spin about its own axis has
            // the tiny inertia of its cross-section) that would only cost explicit steps.
            locked.push(2);
            for s in 0..layout.n_bodies {
                locked.extend([layout.v_omega(s), layout.v_omega(s) + 1]);
            }
        }
        locked.sort_unstable();
        locked.dedup();
        let first_frequency = integrals.iter().map(spin::first_frequency).collect();
        let prescribed = model
            .prescribed
            .as_ref()
            .map(|p| (layout.v_omega(0) + 2, p.rotation.clone()));
        let deflection_bounds = (model.bodies.iter().enumerate())
            .filter_map(|(s, b)| match &b.kind {
                BodyKind::Beam(bm) => Some((s, bm.length)),
                // Its modes are scaled to a largest nodal translation of 1: q is a displacement.
                BodyKind::Modal(m) => Some((s, m.size())),
                BodyKind::Rigid(_) => None,
            })
            .flat_map(|(s, len)| (0..layout.n_q[s]).map(move |k| (s, len, k)))
            .map(|(s, len, k)| (layout.q_off[s] + k, len, s))
            .collect();
        Nonlinear {
            names: model.bodies.iter().map(|b| b.name.clone()).collect(),
            layout,
            subs: integrals.into_iter().map(Substructure::new).collect(),
            parent: model.bodies.iter().map(|b| b.parent).collect(),
            hinge: model.bodies.iter().map(|b| b.hinge).collect(),
            phi_hinge,
            psi_hinge,
            tip,
            root_fixed: model.bodies[0].fixed,
            deflection_bounds,
            locked,
            torquers,
            actuators,
            feedback: Feedback::from_model(model),
            prescribed,
            stiffening: model.simulation.geometric_stiffening,
            gravity: model.simulation.gravity,
            gravity_on: model.simulation.gravity != Vector3::zeros(),
            stiffness_check: true,
            first_frequency,
            law: crate::law::with_inputs(
                Arc::new(Feedback::from_model(model)),
                model.inputs.as_ref(),
            ),
            segment_mid: None,
            breakpoints,
        }
    }

    /// The initial state from the model's `initial` tables.
    pub fn initial_state(&self, model: &Model) -> DVector<f64> {
        let lay = &self.layout;
        let np = lay.n_pos();
        let mut x = DVector::zeros(lay.dim() + self.law.state_dim());
        self.law.initial_state(&mut x.as_mut_slice()[lay.dim()..]);
        let root = &model.bodies[0].initial;
        x.fixed_rows_mut::<3>(0).copy_from(&root.position);
        x.fixed_rows_mut::<3>(np).copy_from(&root.velocity);
        for (s, b) in model.bodies.iter().enumerate() {
            x.fixed_rows_mut::<3>(lay.theta(s))
                .copy_from(&b.initial.theta);
            x.fixed_rows_mut::<3>(np + lay.v_omega(s))
                .copy_from(&b.initial.omega);
            for (k, &v) in b.initial.q.iter().enumerate() {
                x[lay.q(s) + k] = v;
            }
            for (k, &v) in b.initial.p.iter().enumerate() {
                x[np + lay.v_p(s) + k] = v;
            }
        }
        if self.root_fixed {
            x.fixed_rows_mut::<3>(np).fill(0.0);
            x.fixed_rows_mut::<3>(np + lay.v_omega(0)).fill(0.0);
        }
        if let Some((i, profile)) = &self.prescribed {
            x[np + i] = profile.rate(0.0);
        }
        x
    }

    /// Body states for output: positions, angles, velocities, elastic coordinates, tips.
    pub fn body_states(&self, x: &[f64]) -> Vec<BodySnapshot> {
        let k = self.kinematics(x);
        let lay = &self.layout;
        (0..lay.n_bodies)
            .map(|s| {
                let (q, p) = self.slices(x, s);
                let (pt, phi) = &self.tip[s];
                let mut local = *pt;
                if !q.is_empty() {
                    let d = phi * DVector::from_column_slice(q);
                    local += Vector3::new(d[0], d[1], d[2]);
                }
                BodySnapshot {
                    r: k.r[s],
                    theta: Vector3::new(x[lay.theta(s)], x[lay.theta(s) + 1], x[lay.theta(s) + 2]),
                    v: k.v[s],
                    omega: k.omega[s],
                    q: q.to_vec(),
                    p: p.to_vec(),
                    c: k.c[s],
                    tip: k.r[s] + k.c[s].transpose() * local,
                }
            })
            .collect()
    }

    pub fn torque_value(&self, profile: &Profile, t: f64) -> f64 {
        let t_ref = self.segment_mid.unwrap_or(t);
        profile.value_on_piece(t, t_ref)
    }

    /// Actuator force amplitudes at `(t, x)` (N), from the control law.
    pub fn actuator_forces(&self, t: f64, x: &[f64]) -> Vec<f64> {
        self.actuator_forces_of(t, x)
    }

    /// [`Self::actuator_forces`] in scalar `T`. The law is evaluated on the values; for dual
    /// numbers its derivative comes from [`ActuatorLaw::sensitivities`] by the chain rule,
    /// `du = du/dy dy + du/dx dx` (a saturated force has none). The caller of a dual
    /// evaluation checks first that the law provides them ([`Self::exact_jacobian_available`]).
    ///
    /// A law with a state (an observer, [`ActuatorLaw::state_dim`]) reads it from the tail of
    /// `x` (the solution's state `[x; z]`), on values only: such a law gives no sensitivities.
    fn actuator_forces_of<T: Scalar>(&self, t: f64, x: &[T]) -> Vec<T> {
        let n_u = self.actuators.len();
        if n_u == 0 || !self.law.active() {
            return vec![T::zero(); n_u];
        }
        let nd = self.layout.dim();
        if x.len() > nd {
            let y: Vec<f64> = self.velocity_sensors_of(x).iter().map(T::re).collect();
            let xr: Vec<f64> = x.iter().map(T::re).collect();
            let m = Measured {
                t,
                velocity: &y,
                state: &xr[..nd],
            };
            let mut u = vec![0.0; n_u];
            self.law.forces_with_state(&m, &xr[nd..], &mut u);
            return u.iter().map(|&v| T::c(v)).collect();
        }
        let y = self.velocity_sensors_of(x);
        let yr: Vec<f64> = y.iter().map(T::re).collect();
        let xr: Vec<f64> = x.iter().map(T::re).collect();
        let m = Measured {
            t,
            velocity: &yr,
            state: &xr,
        };
        let mut u = vec![0.0; n_u];
        self.law.forces(&m, &mut u);
        let mut ut: Vec<T> = u.iter().map(|&v| T::c(v)).collect();
        if T::DUAL {
            let mut du_dy = vec![0.0; n_u * n_u];
            let mut du_dx = vec![0.0; n_u * x.len()];
            self.law.sensitivities(&m, &mut du_dy, &mut du_dx);
            for (i, ui) in ut.iter_mut().enumerate() {
                for (j, (yj, yrj)) in y.iter().zip(&yr).enumerate() {
                    let g = du_dy[i * n_u + j];
                    if g != 0.0 {
                        *ui += (*yj - T::c(*yrj)) * T::c(g);
                    }
                }
                for (k, (xk, xrk)) in x.iter().zip(&xr).enumerate() {
                    let g = du_dx[i * x.len() + k];
                    if g != 0.0 {
                        *ui += (*xk - T::c(*xrk)) * T::c(g);
                    }
                }
            }
        }
        ut
    }

    /// The collocated velocity sensors of (87): `d_i^T Phi_i p` of each actuator (m/s).
    pub fn velocity_sensors(&self, x: &[f64]) -> Vec<f64> {
        self.velocity_sensors_of(x)
    }

    /// Generalized loads (F, M about the origin, Q) on every body, eq. (28), at time `t`: the
    /// torquers' profiles and the control law's actuator forces.
    #[allow(clippy::type_complexity)]
    fn loads<T: Scalar>(&self, t: f64, x: &[T]) -> Vec<(Vector3<T>, Vector3<T>, DVector<T>)> {
        let torques: Vec<T> = (self.torquers.iter())
            .map(|(_, profile)| T::c(self.torque_value(profile, t)))
            .collect();
        self.loads_of(x, &torques, &self.actuator_forces_of(t, x))
    }

    /// Total kinetic and strain energy (J).
    pub fn energy(&self, x: &[f64]) -> (f64, f64) {
        let k = self.kinematics(x);
        let mut acc = (0.0, 0.0);
        for s in 0..self.layout.n_bodies {
            let (q, p) = self.slices(x, s);
            let inr = self.subs[s].inertia(q);
            let nu = nu_vector(&k.v[s], &k.omega[s], p);
            let (t, u) = self.subs[s].energies(&inr, &nu, q);
            acc.0 += t;
            acc.1 += u;
        }
        acc
    }

    /// The potential energy of gravity at `x` (J): `-g . sum_s (m_s R_s + C_s^T S_s(q))`, the
    /// mass-weighted height of every body's deformed mass. With [`Self::energy`] it makes the
    /// total energy that the loads' power changes.
    pub fn gravity_energy(&self, x: &[f64]) -> f64 {
        if !self.gravity_on {
            return 0.0;
        }
        let k = self.kinematics(x);
        (0..self.layout.n_bodies)
            .map(|s| {
                let (q, _) = self.slices(x, s);
                let inr = self.subs[s].inertia(q);
                let moment = k.r[s] * self.subs[s].ig.mass + k.c[s].transpose() * inr.s;
                -self.gravity.dot(&moment)
            })
            .sum()
    }

    /// Power dissipated by the bodies' structural damping at `x` (W): `sum_s p_s^T C_s p_s`
    /// ([`crate::integrals::Integrals::c_q`]), the rate at which it takes energy out of
    /// [`Self::energy`].
    pub fn damping_power(&self, x: &[f64]) -> f64 {
        (0..self.layout.n_bodies)
            .filter(|&s| self.layout.n_q[s] > 0)
            .map(|s| {
                let (_, p) = self.slices(x, s);
                let p = DVector::from_column_slice(p);
                p.dot(&(&self.subs[s].ig.c_q * &p))
            })
            .sum()
    }

    /// Power of the torquers and actuators at `(t, x)` (W): `sum m . (w + Psi p)` and
    /// `sum f . (velocity of the actuator point)`.
    pub fn input_power(&self, t: f64, x: &[f64]) -> f64 {
        let k = self.kinematics(x);
        let lay = &self.layout;
        let mut pw = 0.0;
        for (tq, profile) in &self.torquers {
            let m = tq.dir * self.torque_value(profile, t);
            let (_, p) = self.slices(x, tq.body);
            let mut rate = k.omega[tq.body];
            if lay.n_q[tq.body] > 0 {
                let d = &tq.shape * DVector::from_column_slice(p);
                rate += Vector3::new(d[0], d[1], d[2]);
            }
            pw += m.dot(&rate);
        }
        for (a, u) in self.actuators.iter().zip(self.actuator_forces(t, x)) {
            let (q, p) = self.slices(x, a.body);
            let mut arm = a.point;
            let mut rel = Vector3::zeros();
            if !q.is_empty() {
                let d = &a.shape * DVector::from_column_slice(q);
                let e = &a.shape * DVector::from_column_slice(p);
                arm += Vector3::new(d[0], d[1], d[2]);
                rel = Vector3::new(e[0], e[1], e[2]);
            }
            let vel = k.v[a.body] + k.omega[a.body].cross(&arm) + rel;
            pw += (a.dir * u).dot(&vel);
        }
        pw
    }

    /// Total linear momentum (inertial) and angular momentum about `about` (inertial).
    pub fn momenta(&self, x: &[f64], about: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let k = self.kinematics(x);
        let (mut lin, mut ang) = (Vector3::zeros(), Vector3::zeros());
        for s in 0..self.layout.n_bodies {
            let (q, p) = self.slices(x, s);
            let inr = self.subs[s].inertia(q);
            let (pl, h) = self.subs[s].momenta(&inr, &k.v[s], &k.omega[s], p);
            let ct = k.c[s].transpose();
            lin += ct * pl;
            ang += (k.r[s] - about).cross(&(ct * pl)) + ct * h;
        }
        (lin, ang)
    }

    /// Inertial centre of mass (m).
    pub fn center_of_mass(&self, x: &[f64]) -> Vector3<f64> {
        let k = self.kinematics(x);
        let (mut acc, mut m) = (Vector3::zeros(), 0.0);
        for s in 0..self.layout.n_bodies {
            let (q, _) = self.slices(x, s);
            let inr = self.subs[s].inertia(q);
            acc += self.subs[s].ig.mass * k.r[s] + k.c[s].transpose() * inr.s;
            m += self.subs[s].ig.mass;
        }
        acc / m
    }
}

impl<N: Scalar> Nonlinear<N> {
    /// Body `s`'s elastic coordinates and velocities in `x`.
    pub fn slices<'a, T>(&self, x: &'a [T], s: usize) -> (&'a [T], &'a [T]) {
        let lay = &self.layout;
        let np = lay.n_pos();
        let (q0, n) = (lay.q(s), lay.n_q[s]);
        let p0 = np + lay.v_p(s);
        (&x[q0..q0 + n], &x[p0..p0 + n])
    }

    /// Positions, velocities, `T_s` and `T_dot_s v` of every body (recursive, parents first).
    pub fn kinematics<T: Lift<N>>(&self, x: &[T]) -> KinematicsNl<T> {
        let lay = &self.layout;
        let n = lay.n_bodies;
        let np = lay.n_pos();
        let at = |i: usize| v3(&x[i..i + 3]);
        let mut k = KinematicsNl {
            c: Vec::with_capacity(n),
            r: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            t_v: Vec::with_capacity(n),
            c_rel: Vec::with_capacity(n),
            u_v: Vec::with_capacity(n),
            a_v: Vec::with_capacity(n),
        };
        for s in 0..n {
            let c = direction_cosines(&at(lay.theta(s)));
            let w = at(np + lay.v_omega(s));
            k.c.push(c);
            k.omega.push(w);
            match self.parent[s] {
                None => {
                    k.r.push(at(0));
                    k.v.push(at(np));
                    let mut t = Matrix3xX::zeros(np);
                    t.fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&Matrix3::<T>::identity());
                    k.u_v.push(t.clone());
                    k.c_rel.push(None);
                    k.t_v.push(t);
                    k.a_v.push(Vector3::zeros());
                }
                Some(p) => {
                    let (qp, pp) = self.slices(x, p);
                    let phi = &self.phi_hinge[s];
                    let (dq, dp) = if qp.is_empty() {
                        (Vector3::zeros(), Vector3::zeros())
                    } else {
                        let a = T::mat_vec_n(phi, qp);
                        let b = T::mat_vec_n(phi, pp);
                        (v3(a.as_slice()), v3(b.as_slice()))
                    };
                    let arm = lift3n::<N, T>(&self.hinge[s]) + dq;
                    let cqp = c * k.c[p].transpose();
                    let wp = k.omega[p];
                    let h = k.v[p] + wp.cross(&arm) + dp;
                    let vq = cqp * h;
                    k.r.push(k.r[p] + k.c[p].transpose() * arm);
                    // U_q = U_p's V rows moved to the hinge: T_p - [0, arm~, -Phi] there.
                    let mut u = k.t_v[p].clone();
                    {
                        let mut blk = u.fixed_view_mut::<3, 3>(0, lay.v_omega(p));
                        blk -= skew(&arm);
                    }
                    if lay.n_q[p] > 0 {
                        let mut blk = u.view_mut((0, lay.v_p(p)), (3, lay.n_q[p]));
                        blk += T::lift_n(phi);
                    }
                    k.t_v.push(cqp * &u);
                    k.u_v.push(u);
                    k.c_rel.push(Some(cqp));
                    // a_q = C_qp_dot h + C_qp (a_p + w_p x Phi p_p), C_qp_dot = -w_q~ C_qp + C_qp w_p~.
                    let a = -w.cross(&vq) + cqp * (wp.cross(&h) + k.a_v[p] + wp.cross(&dp));
                    k.a_v.push(a);
                    k.v.push(vq);
                }
            }
        }
        k
    }

    /// The collocated velocity sensors of (87) in scalar `T`: `d_i^T Phi_i p` of each
    /// actuator (m/s; 0 on a rigid body).
    pub fn velocity_sensors_of<T: Lift<N>>(&self, x: &[T]) -> Vec<T> {
        self.actuators
            .iter()
            .map(|a| {
                let (_, p) = self.slices(x, a.body);
                if p.is_empty() {
                    T::zero()
                } else {
                    lift3n::<N, T>(&a.dir).dot(&v3(T::mat_vec_n(&a.shape, p).as_slice()))
                }
            })
            .collect()
    }

    /// Generalized loads (F, M about the origin, Q) on every body, eq. (28), from the torquers'
    /// torques `torques` (N m, one each) and the actuators' force amplitudes `forces` (N).
    #[allow(clippy::type_complexity)]
    fn loads_of<T: Lift<N>>(
        &self,
        x: &[T],
        torques: &[T],
        forces: &[T],
    ) -> Vec<(Vector3<T>, Vector3<T>, DVector<T>)> {
        let lay = &self.layout;
        let mut out: Vec<_> = (0..lay.n_bodies)
            .map(|s| {
                (
                    Vector3::zeros(),
                    Vector3::zeros(),
                    DVector::zeros(lay.n_q[s]),
                )
            })
            .collect();
        for ((tq, _), &torque) in self.torquers.iter().zip(torques) {
            let m = lift3n::<N, T>(&tq.dir) * torque;
            let o = &mut out[tq.body];
            o.1 += m;
            if lay.n_q[tq.body] > 0 {
                o.2 += T::tr_mat_vec_n(&tq.shape, m.as_slice());
            }
        }
        for (a, &u) in self.actuators.iter().zip(forces) {
            let f = lift3n::<N, T>(&a.dir) * u;
            let (q, _) = self.slices(x, a.body);
            let mut arm = lift3n::<N, T>(&a.point);
            if !q.is_empty() {
                arm += v3(T::mat_vec_n(&a.shape, q).as_slice());
            }
            let o = &mut out[a.body];
            o.0 += f;
            o.1 += arm.cross(&f);
            if lay.n_q[a.body] > 0 {
                o.2 += T::tr_mat_vec_n(&a.shape, f.as_slice());
            }
        }
        out
    }

    /// Adds gravity's generalized loads on body `s` to `f` (its `[F; M; Q]` rows): with `g_s =
    /// C_s g` in body axes, `F = m g_s`, `M = S(q) x g_s` (`s_q`, the first moment of the
    /// deformed body) and `Q = Phibar^T g_s`, the virtual work of `dm g_s` over every mass
    /// element at `r + Phi q`.
    fn gravity_loads<T: Lift<N>>(
        &self,
        s: usize,
        c: &Matrix3<T>,
        s_q: &Vector3<T>,
        f: &mut DVector<T>,
    ) {
        let ig = &self.subs[s].ig;
        let g = c * lift3n::<N, T>(&self.gravity);
        let mut lin = f.fixed_rows_mut::<3>(0);
        lin += g * T::num(ig.mass);
        let mut ang = f.fixed_rows_mut::<3>(3);
        ang += s_q.cross(&g);
        if ig.n_q > 0 {
            let mut el = f.rows_mut(6, ig.n_q);
            el += T::tr_mat_vec_n(&ig.phi_bar, g.as_slice());
        }
    }

    /// Eqs. (18)-(19) before any velocity is held: the kinematic rows (19) into `dx[..n_pos]`
    /// and `(sum T^T Mass T, sum T^T (rhs + loads - Mass a))` on every velocity, at the state
    /// `x` with the torquers' torques `torques` (N m, one each) and the actuators' force
    /// amplitudes `forces` (N). What the generator traces for the generated nonlinear solution
    /// (the loads as inputs, the held velocities left to it).
    pub fn system_at_loads<T: Lift<N>>(
        &self,
        x: &[T],
        torques: &[T],
        forces: &[T],
        dx: &mut [T],
    ) -> Result<(DMatrix<T>, DVector<T>), String> {
        let loads = self.loads_of(x, torques, forces);
        self.system(x, &loads, dx)
    }

    /// [`Self::system_at_loads`] at the generalized loads `loads` (eq. 28) of every body; `Err`:
    /// an attitude at the 1-2-3 angles' singularity, the message names the body.
    #[allow(clippy::type_complexity)]
    fn system<T: Lift<N>>(
        &self,
        x: &[T],
        loads: &[(Vector3<T>, Vector3<T>, DVector<T>)],
        dx: &mut [T],
    ) -> Result<(DMatrix<T>, DVector<T>), String> {
        let lay = &self.layout;
        let n = lay.n_bodies;
        let np = lay.n_pos();
        let k = self.kinematics(x);
        // Kinematic rows (19): R_dot_1 = C_1^T V_1, theta_dot = D^-1 omega, q_dot = p.
        let r1 = k.c[0].transpose() * k.v[0];
        dx[0..3].copy_from_slice(r1.as_slice());
        for s in 0..n {
            let th = v3(&x[lay.theta(s)..]);
            let td = theta_dot(&th, &k.omega[s]).map_err(|g| g.message(&self.names[s]))?;
            dx[lay.theta(s)..lay.theta(s) + 3].copy_from_slice(td.as_slice());
            let (q0, nq) = (lay.q(s), lay.n_q[s]);
            let p0 = np + lay.v_p(s);
            dx[q0..q0 + nq].copy_from_slice(&x[p0..p0 + nq]);
        }
        // Dynamic rows: (sum T^T Mass T) v_dot = sum T^T (rhs + loads - Mass a).
        let mut a_mat = DMatrix::zeros(np, np);
        let mut b_vec = DVector::zeros(np);
        for s in 0..n {
            let sub = &self.subs[s];
            let nq = lay.n_q[s];
            let (q, p) = self.slices(x, s);
            let inr = sub.inertia(q);
            let mut mass = DMatrix::zeros(6 + nq, 6 + nq);
            sub.mass_matrix_inplace(&inr, &mut mass);
            let mut f = DVector::zeros(6 + nq);
            sub.rhs_inplace(&inr, &k.v[s], &k.omega[s], q, p, &mut f);
            if self.stiffening && nq > 0 {
                // Centrifugal (geometric) stiffening, docs/derivation.md: -K_g(omega) q.
                let kg = sub.ig.k_geometric(&k.omega[s]) * DVector::from_column_slice(q);
                let mut a = f.rows_mut(6, nq);
                a -= kg;
            }
            if self.gravity_on {
                self.gravity_loads(s, &k.c[s], &inr.s, &mut f);
            }
            let (fl, ml, ql) = &loads[s];
            {
                let mut a = f.fixed_rows_mut::<3>(0);
                a += fl;
            }
            {
                let mut a = f.fixed_rows_mut::<3>(3);
                a += ml;
            }
            if nq > 0 {
                let mut a = f.rows_mut(6, nq);
                a += ql;
            }
            // f -= Mass [a_s; 0; 0]
            let bias = mass.columns(0, 3) * k.a_v[s];
            f -= bias;
            project_body(
                &mut a_mat,
                &mut b_vec,
                &k,
                s,
                lay,
                T::num(sub.ig.mass),
                &mass,
                &f,
            );
        }
        Ok((a_mat, b_vec))
    }

    /// The same system with every number mapped by `f`, in one fixed order (which the generated
    /// code's `numbers::nonlinear_names` names): each body's integrals
    /// ([`Integrals::map_numbers`]), then each body's hinge point, `Phi_p` and `Psi_p` at it,
    /// then each torquer's point, axis and `Psi`, then each actuator's point, direction and `Phi`,
    /// then gravity.
    pub fn map_numbers<M: Scalar>(&self, mut f: impl FnMut(N) -> M) -> Nonlinear<M> {
        let f = &mut f;
        let subs = (self.subs.iter())
            .map(|s| Substructure::new(s.ig.map_numbers(f)))
            .collect();
        let mut hinge = Vec::new();
        let mut phi_hinge = Vec::new();
        let mut psi_hinge = Vec::new();
        for s in 0..self.hinge.len() {
            hinge.push(self.hinge[s].map(&mut *f));
            phi_hinge.push(self.phi_hinge[s].map(&mut *f));
            psi_hinge.push(self.psi_hinge[s].map(&mut *f));
        }
        let torquers = (self.torquers.iter())
            .map(|(l, p)| (l.map_numbers(f), p.clone()))
            .collect();
        let actuators = self.actuators.iter().map(|l| l.map_numbers(f)).collect();
        let gravity = self.gravity.map(&mut *f);
        Nonlinear {
            names: self.names.clone(),
            layout: self.layout.clone(),
            subs,
            parent: self.parent.clone(),
            hinge,
            phi_hinge,
            psi_hinge,
            tip: self.tip.clone(),
            deflection_bounds: self.deflection_bounds.clone(),
            root_fixed: self.root_fixed,
            locked: self.locked.clone(),
            torquers,
            actuators,
            feedback: self.feedback.clone(),
            prescribed: self.prescribed.clone(),
            stiffening: self.stiffening,
            gravity,
            gravity_on: self.gravity_on,
            stiffness_check: self.stiffness_check,
            first_frequency: self.first_frequency.clone(),
            law: self.law.clone(),
            segment_mid: self.segment_mid,
            breakpoints: self.breakpoints.clone(),
        }
    }
}

impl Snapshots for Nonlinear {
    fn snapshot(&self, x: &[f64]) -> Vec<BodySnapshot> {
        self.body_states(x)
    }
}

/// `[V; omega; p]` of one body.
pub fn nu_vector(v: &Vector3<f64>, w: &Vector3<f64>, p: &[f64]) -> DVector<f64> {
    let mut nu = DVector::zeros(6 + p.len());
    nu.fixed_rows_mut::<3>(0).copy_from(v);
    nu.fixed_rows_mut::<3>(3).copy_from(w);
    nu.rows_mut(6, p.len()).copy_from_slice(p);
    nu
}

impl Dynamics for Nonlinear {
    /// The nonlinear state and, for a law with a state (an observer's estimate), that state
    /// after it.
    fn dim(&self) -> usize {
        self.layout.dim() + self.law.state_dim()
    }

    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.segment_mid = Some(0.5 * (t_start + t_end));
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        self.check_motion(t, x)?;
        let np = self.layout.n_pos();
        let (a_mat, b_vec) = self.assemble(t, x, dx)?;
        let chol = a_mat.cholesky().ok_or_else(|| DynamicsError {
            t,
            message: "the system mass matrix T^T M T is not positive definite".into(),
        })?;
        let vd = chol.solve(&b_vec);
        dx[np..2 * np].copy_from_slice(vd.as_slice());
        if x.len() > 2 * np {
            // The law's own state (an observer's estimate) from the sensors on the plant.
            let u = self.actuator_forces(t, x);
            let y = self.velocity_sensors(x);
            let m = Measured {
                t,
                velocity: &y,
                state: &x[..2 * np],
            };
            self.law.state_rhs(&m, &x[2 * np..], &u, &mut dx[2 * np..]);
        }
        Ok(())
    }

    /// The torque and prescribed-motion switches and the law's nodes (an LQR's table,
    /// [`ActuatorLaw::breakpoints`]).
    fn breakpoints(&self) -> Vec<f64> {
        crate::law::merged_breakpoints(self.breakpoints.clone(), self.law.breakpoints())
    }

    fn state_name(&self, i: usize) -> String {
        self.state_name_of(i)
    }

    fn attitude_angles(&self) -> Vec<(String, usize)> {
        (self.names.iter().enumerate())
            .map(|(s, name)| (name.clone(), self.layout.theta(s) + 1))
            .collect()
    }

    /// The exact Jacobian by forward-mode automatic differentiation of [`Self::assemble`]:
    /// `x_dot = [kinematic rows (19); A(x)^-1 b(t, x)]`, so the dynamic rows are
    /// `A^-1 (db/dx - (dA/dx) v_dot)` (one Cholesky factor of the `f64` `A`, one solve per
    /// column); `dA/dx` and `db/dx` come from the assembly on dual numbers, [`DUAL_WIDTH`]
    /// columns per pass. Every term is covered: elastic terms, hinges, geometric stiffening,
    /// the held and prescribed velocities, torquer profiles (time only), and the actuators
    /// through the law's sensitivities; `Ok(false)` (finite differences) when the law provides
    /// none.
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        if !self.exact_jacobian_available(t, x) {
            return Ok(false);
        }
        let n = self.layout.dim();
        let np = self.layout.n_pos();
        let mut dx = vec![0.0; n];
        let (a, b) = self.assemble(t, x, &mut dx)?;
        let chol = a.cholesky().ok_or_else(|| DynamicsError {
            t,
            message: "the system mass matrix T^T M T is not positive definite".into(),
        })?;
        let vd = chol.solve(&b);
        let mut dxd = vec![Dual::from_re(0.0); n];
        let mut r = DVector::zeros(np);
        for j0 in (0..n).step_by(DUAL_WIDTH) {
            let xd = seeded(x, j0);
            let (ad, bd) = self.assemble(t, &xd, &mut dxd)?;
            for k in 0..DUAL_WIDTH.min(n - j0) {
                let j = j0 + k;
                for i in 0..np {
                    jac[i * n + j] = eps(&dxd[i], k);
                    r[i] = eps(&bd[i], k);
                }
                for (c, &vc) in vd.iter().enumerate() {
                    if vc != 0.0 {
                        for i in 0..np {
                            r[i] -= eps(&ad[(i, c)], k) * vc;
                        }
                    }
                }
                let col = chol.solve(&r);
                for i in 0..np {
                    jac[(np + i) * n + j] = col[i];
                }
            }
        }
        Ok(true)
    }

    fn jacobian_kind(&self) -> JacobianKind {
        JacobianKind::DualNumbers
    }
}

impl Nonlinear {
    /// Whether [`Dynamics::jacobian`] is exact at `(t, x)`: everything in the right-hand side
    /// has a derivative except an actuator law that provides no sensitivities
    /// ([`ActuatorLaw::sensitivities`]).
    pub fn exact_jacobian_available(&self, t: f64, x: &[f64]) -> bool {
        let n_u = self.actuators.len();
        if n_u == 0 || !self.law.active() {
            return true;
        }
        if self.law.state_dim() > 0 {
            // NOTE: a law with a state gives no sensitivities of its state's rhs.
            return false;
        }
        let y = self.velocity_sensors(x);
        let m = Measured {
            t,
            velocity: &y,
            state: x,
        };
        self.law
            .sensitivities(&m, &mut vec![0.0; n_u * n_u], &mut vec![0.0; n_u * x.len()])
    }
}

impl Nonlinear {
    /// The kinematic rows (19) into `dx[..n_pos]` and the projected dynamic equations
    /// `(sum T^T Mass T) v_dot = sum T^T (rhs + loads - Mass a)` as `(matrix, right-hand side)`.
    ///
    /// Generic over the scalar: `f64` for the right-hand side, dual numbers for the exact
    /// Jacobian ([`Dynamics::jacobian`]).
    pub fn assemble<T: Scalar>(
        &self,
        t: f64,
        x: &[T],
        dx: &mut [T],
    ) -> Result<(DMatrix<T>, DVector<T>), DynamicsError> {
        let loads = self.loads(t, x);
        let (mut a_mat, mut b_vec) = self
            .system(x, &loads, dx)
            .map_err(|message| DynamicsError { t, message })?;
        // Held velocities: a clamped root (V_1 = omega_1 = 0), out-of-plane motion, and a
        // prescribed root spin, whose acceleration enters the free equations as a known input.
        let known: Vec<(usize, T)> = (self.held_accelerations(t).into_iter())
            .map(|(i, a)| (i, T::c(a)))
            .collect();
        spin::hold(&mut a_mat, &mut b_vec, &self.locked, &known);
        Ok((a_mat, b_vec))
    }

    /// The held velocities with a nonzero known acceleration `(index, v_dot)`: the prescribed
    /// root spin's `theta_ddot(t)`, on the piece of the current integrator segment.
    pub fn held_accelerations(&self, t: f64) -> Vec<(usize, f64)> {
        self.prescribed
            .iter()
            .map(|(i, p)| (*i, p.acceleration(t, self.segment_mid.unwrap_or(t))))
            .collect()
    }

    /// The checks of every right-hand side of the nonlinear solution at the state `x` (its
    /// layout): the elastic coordinates within their beams ([`Self::check_deflections`], with a
    /// spin's hint) and a prescribed spin's frozen-rate stiffness
    /// ([`Self::check_spin_stiffness`]). The generated nonlinear scene runs the same checks.
    pub fn check_motion(&self, t: f64, x: &[f64]) -> Result<(), DynamicsError> {
        let np = self.layout.n_pos();
        let q0 = self.layout.q(0);
        let omega =
            |s: usize| Vector3::new(x[np + 3 + 3 * s], x[np + 4 + 3 * s], x[np + 5 + 3 * s]);
        self.check_deflections(
            t,
            &x[q0..q0 + self.layout.n_q_total()],
            "the maneuver is too violent for this discretization",
        )
        .map_err(|e| self.spin_hint(e, omega))?;
        self.check_spin_stiffness(t, omega, "nonlinear")
    }

    /// Stops a run whose elastic coordinates outgrow their beams: `q` holds every body's
    /// coordinates in layout order. The model is one of small elastic deflections (`u = Phi q`,
    /// eq. 12, no foreshortening); a coordinate larger than the beam means it no longer applies.
    /// One flat loop over the bounds (it runs on every right-hand side of the nonlinear and the
    /// perturbed solutions, generic and generated); the first coordinate out of bounds, or NaN,
    /// in layout order names the error.
    pub fn check_deflections(&self, t: f64, q: &[f64], what: &str) -> Result<(), DynamicsError> {
        // `!(a <= b)`, not `a > b`: a NaN coordinate is out of bounds too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let outgrown = (self.deflection_bounds.iter()).find(|&&(i, len, _)| !(q[i].abs() <= len));
        let Some(&(i, len, s)) = outgrown else {
            return Ok(());
        };
        Err(DynamicsError {
            t,
            message: format!(
                "body `{}`: elastic coordinate q.{} = {:.4e} m is larger than the beam ({len} m \
                 long); the small-deflection model (eq. 12) no longer describes this motion; \
                 {what}",
                self.names[s],
                i - self.layout.q_off[s] + 1,
                q[i]
            ),
        })
    }

    /// A human name for state component `i`.
    pub fn state_name_of(&self, i: usize) -> String {
        let lay = &self.layout;
        let np = lay.n_pos();
        if i >= lay.dim() {
            return format!("the law's state (estimate x^[{}])", i - lay.dim());
        }
        let (vel, j) = if i >= np { (true, i - np) } else { (false, i) };
        let ax = ["x", "y", "z"];
        if j < 3 {
            return format!(
                "{}.{}.{}",
                self.names[0],
                if vel { "V" } else { "R" },
                ax[j]
            );
        }
        if j < 3 + 3 * lay.n_bodies {
            let (s, c) = ((j - 3) / 3, (j - 3) % 3);
            return if vel {
                format!("{}.omega.{}", self.names[s], ax[c])
            } else {
                format!("{}.theta.{}", self.names[s], c + 1)
            };
        }
        let e = j - 3 - 3 * lay.n_bodies;
        let s = (0..lay.n_bodies)
            .rfind(|&b| lay.n_q[b] > 0 && lay.q_off[b] <= e)
            .unwrap_or(0);
        format!(
            "{}.{}.{}",
            self.names[s],
            if vel { "p" } else { "q" },
            e - lay.q_off[s] + 1
        )
    }
}

/// Adds body `s`'s (mass `m`) `T_s^T Mass_s T_s` and `T_s^T f_s` (eq. 18) to the projected system, for
/// `T_s = [C_sp U_s; sel]` (the V rows from the recursion, [`KinematicsNl::u_v`]; `sel`
/// selects the body's own angular and elastic velocities) and `Mass_s = [m I, B; B^T, E]`:
///
/// `T^T Mass T = m U^T U + U^T Y + Y^T U + sel^T E sel`, `Y = C_sp^T B sel`, and
/// `T^T f = U^T (C_sp^T f_V) + sel^T f_rest`,
///
/// using `C_sp^T C_sp = I` exactly: the same sums as the dense product, in fewer operations,
/// and in a traced graph no products of a rotation with its transpose, which no simplifier
/// reduces to the identity.
fn project_body<T: Scalar>(
    a_mat: &mut DMatrix<T>,
    b_vec: &mut DVector<T>,
    k: &KinematicsNl<T>,
    s: usize,
    lay: &Layout,
    m: T,
    mass: &DMatrix<T>,
    f: &DVector<T>,
) {
    let nq = lay.n_q[s];
    // The velocities `sel` picks, in the order of Mass_s's rows after the first three.
    let own: Vec<usize> = (0..3)
        .map(|i| lay.v_omega(s) + i)
        .chain((0..nq).map(|j| lay.v_p(s) + j))
        .collect();
    let u = &k.u_v[s];
    let back = |m: Matrix3xX<T>| match &k.c_rel[s] {
        Some(c) => c.transpose() * m,
        None => m,
    };
    // Y = C_sp^T B sel: B's columns placed at the body's own velocities.
    let mut b_sel = Matrix3xX::zeros(lay.n_pos());
    for (col, &i) in own.iter().enumerate() {
        b_sel.set_column(i, &mass.fixed_view::<3, 1>(0, 3 + col));
    }
    let y = back(b_sel);
    let uy = u.transpose() * &y;
    *a_mat += u.transpose() * u * m + &uy + uy.transpose();
    for (r, &i) in own.iter().enumerate() {
        for (c, &j) in own.iter().enumerate() {
            a_mat[(i, j)] += mass[(3 + r, 3 + c)];
        }
    }
    let f_v = back(Matrix3xX::from_column_slice(&[f[0], f[1], f[2]]));
    *b_vec += u.transpose() * f_v.column(0);
    for (r, &i) in own.iter().enumerate() {
        b_vec[i] += f[3 + r];
    }
}
