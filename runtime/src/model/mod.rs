//! The model: what a model file describes, after parsing and validation.
//!
//! A model file (TOML, see `docs/model-format.md`) is read into the raw types of [`file`], checked
//! by [`validate`] and turned into a [`Model`]: bodies in tree order (every parent before its
//! children, the root first), all names resolved to indices, all points in body axes (m), all
//! units SI. A `Model` never changes after it is built; working memory lives elsewhere.
//!
//! Conventions (the paper's, Sec. II and VI):
//! - every body has body axes `x_s y_s z_s` embedded in the undeformed body;
//! - a child's body-axes origin is at its hinge; the hinge is a point `L_pq` fixed in the parent's
//!   body axes (eq. 42a); hinges constrain translation and leave rotation free (spherical);
//! - a beam lies along its body x axis, from `xi[0]*length` to `xi[1]*length`;
//! - attitudes are 1-2-3 angles `theta_s` (eq. 80), angular velocities are body-axes `omega_s`.

pub mod edit;
pub mod error;
pub mod file;
pub mod inputs;
pub mod modal;
pub mod prescribed;
pub mod validate;

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;

pub use error::ModelError;
pub use modal::Modal;
pub use prescribed::{Prescribed, SpinProfile};

/// A validated model. Build one with [`Model::from_file`] or [`Model::from_str`].
#[derive(Debug, Clone)]
pub struct Model {
    /// Model name (the file stem unless the file sets `name`).
    pub name: String,
    /// The file it was read from (for messages and generated headers).
    pub source: PathBuf,
    /// Bodies in tree order: `bodies[0]` is the root, every parent comes before its children,
    /// siblings keep the order in which they were declared.
    pub bodies: Vec<Body>,
    pub torquers: Vec<Torquer>,
    pub actuators: Vec<Actuator>,
    /// `[control] force_limit`: the largest force of every actuator (N), whatever the law;
    /// `None`: unlimited.
    pub force_limit: Option<f64>,
    /// `[control.lqr]`: the LQR weights, present when `[control] law = "lqr"`.
    pub lqr: Option<LqrWeights>,
    pub control: Control,
    pub simulation: Simulation,
    /// A body whose rotation is a given function of time (`[[prescribed]]`, see
    /// [`prescribed`]); `None` when every body moves freely.
    pub prescribed: Option<Prescribed>,
    /// The `[maneuver]` target of `flexmb design`, if the file has one.
    pub maneuver: Option<Maneuver>,
    /// Inputs set from outside between steps ([`Model::with_inputs`]); never from a file.
    pub inputs: Option<std::sync::Arc<inputs::Inputs>>,
}

impl Model {
    /// The model with inputs set from outside between steps ([`inputs::Inputs`], all zero):
    /// each torquer's profile gains its input torque, each actuator's law its input force, in
    /// every solution built from the returned model.
    pub fn with_inputs(&self) -> (Model, std::sync::Arc<inputs::Inputs>) {
        let inputs = std::sync::Arc::new(inputs::Inputs::new(
            self.torquers.len(),
            self.actuators.len(),
        ));
        let mut m = self.clone();
        for (index, t) in m.torquers.iter_mut().enumerate() {
            t.profile = Profile::Input {
                base: Box::new(t.profile.clone()),
                inputs: inputs.clone(),
                index,
            };
        }
        m.inputs = Some(inputs.clone());
        (m, inputs)
    }

    /// Reads, parses and validates a model file.
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Io {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates model text; `path` is used in messages only.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, path: impl AsRef<std::path::Path>) -> Result<Model, ModelError> {
        validate::parse_and_validate(text, path.as_ref())
    }

    /// Index of the body with this name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Whether the root's rigid-body velocities `V_1`, `omega_1` are held rather than solved for:
    /// a fixed root (`fixed = true`, at rest) or a prescribed root rotation (`[[prescribed]]`,
    /// `omega_1z` at the profile's rate). Every solution holds them alike (`Nonlinear::locked`,
    /// the zero order's held velocities, the generated scenes' locked ones).
    pub fn root_held(&self) -> bool {
        self.bodies[0].fixed || self.prescribed.is_some()
    }

    /// Whether the scene's motion stays in the inertial X-Y plane for all time: every body starts
    /// in the plane (theta.1 = theta.2 = 0, omega.x = omega.y = 0, no Z velocity), beams bend in
    /// y only, hinges, actuator points, centres of mass lie in the plane, actuator forces act in
    /// it, torquer axes are along z, gravity lies in the plane and rigid bodies have no xz/yz
    /// products of inertia. Then the out-of-plane coordinates stay exactly zero, and a solver
    /// may hold them there.
    pub fn is_planar(&self) -> bool {
        const EPS: f64 = 1e-14;
        let in_plane = |v: &Vector3<f64>| v.z.abs() <= EPS * (1.0 + v.norm());
        let root = &self.bodies[0].initial;
        if root.position.z.abs() > EPS || root.velocity.z.abs() > EPS {
            return false;
        }
        if !in_plane(&self.simulation.gravity) {
            return false;
        }
        for b in &self.bodies {
            let i = &b.initial;
            if i.theta.x.abs() > EPS || i.theta.y.abs() > EPS {
                return false;
            }
            if i.omega.x.abs() > EPS || i.omega.y.abs() > EPS || !in_plane(&b.hinge) {
                return false;
            }
            match &b.kind {
                BodyKind::Beam(bm) => {
                    if bm.bending.iter().any(|d| *d != BendDir::Y) {
                        return false;
                    }
                }
                // In the plane when every node lies in it, moves in it and turns about z.
                BodyKind::Modal(m) => {
                    let flat = |j: &Matrix3<f64>| {
                        j[(0, 2)].abs() <= EPS * j.norm() && j[(1, 2)].abs() <= EPS * j.norm()
                    };
                    let nodes = m
                        .nodes
                        .iter()
                        .all(|n| in_plane(&n.position) && flat(&n.inertia));
                    let modes = m.modes.iter().all(|md| {
                        md.translation.iter().all(in_plane)
                            && md
                                .rotation
                                .iter()
                                .all(|r| r.x.abs() <= EPS && r.y.abs() <= EPS)
                    });
                    if !(nodes && modes) {
                        return false;
                    }
                }
                BodyKind::Rigid(r) => {
                    let j = &r.inertia;
                    if !in_plane(&r.center_of_mass)
                        || j[(0, 2)].abs() > EPS * j.norm()
                        || j[(1, 2)].abs() > EPS * j.norm()
                    {
                        return false;
                    }
                }
            }
        }
        self.actuators
            .iter()
            .all(|a| in_plane(&a.point) && a.direction.z.abs() <= EPS)
            && self
                .torquers
                .iter()
                .all(|t| t.axis.x.abs() <= EPS && t.axis.y.abs() <= EPS)
    }
}

/// One substructure.
#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    /// Index of the parent in `Model::bodies`; `None` for the root.
    pub parent: Option<usize>,
    /// Hinge point `L_pq` on the parent, in the parent's body axes (m); zero for the root.
    pub hinge: Vector3<f64>,
    /// Where the hinge sits on the parent as a beam coordinate, if it was given that way.
    pub hinge_xi: Option<f64>,
    pub kind: BodyKind,
    pub initial: InitialState,
    /// Root only: the body is held at its initial position and attitude (a clamped base); its
    /// rigid-body velocities stay zero.
    pub fixed: bool,
    /// Position of this body's `[[body]]` table in the file (0-based), for messages.
    pub declared_at: usize,
}

#[derive(Debug, Clone)]
pub enum BodyKind {
    Beam(Beam),
    Rigid(Rigid),
    /// A flexible body from finite-element data ([`modal`]).
    Modal(Modal),
}

/// A uniform Euler-Bernoulli beam along its body x axis (Sec. VIII).
#[derive(Debug, Clone)]
pub struct Beam {
    /// Length `l_s` (m).
    pub length: f64,
    /// Diameter of a solid circular cross-section (m), if the file gave one.
    pub diameter: Option<f64>,
    /// Cross-section area `A_s` (m^2).
    pub area: f64,
    /// Second moment of area about the section's y axis, `I_y = int z^2 dA` (m^4): bending in z.
    pub iy: f64,
    /// Second moment of area about the section's z axis, `I_z = int y^2 dA` (m^4): bending in y.
    pub iz: f64,
    /// Density `rho_s` (kg/m^3).
    pub density: f64,
    /// Young's modulus `E` (Pa).
    pub youngs_modulus: f64,
    /// Range `[xi_l, xi_r]` of the nondimensional coordinate `xi = x/l` (the body-axes origin is
    /// `xi = 0` and lies in the range, at an end or inside).
    pub xi: [f64; 2],
    /// Bending directions, each carrying `shapes.functions.len()` elastic coordinates, in this order.
    pub bending: Vec<BendDir>,
    /// Shape functions (eq. 88), the same set for every bending direction.
    pub shapes: ShapeSet,
    /// Modal damping ratios `zeta_k` of the beam's clamped modes (the Ritz vectors of
    /// `K_s v = omega^2 M_s v`), one per elastic coordinate: for each bending direction in the
    /// order of `bending`, its modes ascending in frequency; empty when
    /// the beam is undamped; the integrals form the damping matrix `c_q` from them.
    pub damping_ratio: Vec<f64>,
    /// A section that varies along the length (`section_table`); `None` for a uniform beam.
    /// With a table, the uniform fields hold its mean section: `density` the mean `rho A`
    /// (kg/m) over `area = 1`, `youngs_modulus = 1` and `iy`, `iz` the mean `E I_y`, `E I_z`
    /// (N m^2), so that [`Beam::mass`] is the beam's mass.
    pub table: Option<SectionTable>,
}

/// The section of a non-uniform beam against `xi`, linearly interpolated between the rows:
/// `rho A` (kg/m), the bending stiffnesses `E I_y` (bending in z) and `E I_z` (bending in y)
/// (N m^2), and the sections' rotary inertia per length `rho I_y`, `rho I_z` (kg m; zero when
/// the file gives none). The rows span the beam's `xi` range, strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionTable {
    pub xi: Vec<f64>,
    pub rho_a: Vec<f64>,
    pub ei_y: Vec<f64>,
    pub ei_z: Vec<f64>,
    pub rho_iy: Vec<f64>,
    pub rho_iz: Vec<f64>,
}

impl SectionTable {
    /// `(rho A, E I_y, E I_z)` at `xi` (linear between the rows, the end rows beyond them).
    pub fn at(&self, xi: f64) -> (f64, f64, f64) {
        let n = self.xi.len();
        let k = self.xi[1..n - 1].partition_point(|&x| x <= xi);
        let (a, b) = (self.xi[k], self.xi[k + 1]);
        let s = ((xi - a) / (b - a)).clamp(0.0, 1.0);
        let lerp = |v: &[f64]| v[k] + s * (v[k + 1] - v[k]);
        (lerp(&self.rho_a), lerp(&self.ei_y), lerp(&self.ei_z))
    }

    /// The mean of a column over the table's range (exact for the linear interpolation).
    pub fn mean(&self, column: &[f64]) -> f64 {
        let area: f64 = (0..self.xi.len() - 1)
            .map(|k| 0.5 * (column[k] + column[k + 1]) * (self.xi[k + 1] - self.xi[k]))
            .sum();
        area / (self.xi[self.xi.len() - 1] - self.xi[0])
    }

    /// `H(xi) = int_0^xi rho A(s) s ds` (kg, per unit length squared of `s = x / l`), exact for
    /// the linear `rho A`: the moment of the mass between the origin and `xi`.
    pub fn mass_moment(&self, xi: f64) -> f64 {
        // On a row interval rho A = c0 + c1 s: int (c0 s + c1 s^2) ds = c0 s^2/2 + c1 s^3/3.
        let piece = |k: usize, from: f64, to: f64| {
            let (a, b) = (self.xi[k], self.xi[k + 1]);
            let c1 = (self.rho_a[k + 1] - self.rho_a[k]) / (b - a);
            let c0 = self.rho_a[k] - c1 * a;
            let f = |s: f64| c0 * s * s / 2.0 + c1 * s * s * s / 3.0;
            f(to) - f(from)
        };
        let (lo, hi, sign) = if xi >= 0.0 {
            (0.0, xi, 1.0)
        } else {
            (xi, 0.0, -1.0)
        };
        let mut h = 0.0;
        for k in 0..self.xi.len() - 1 {
            let (a, b) = (self.xi[k].max(lo), self.xi[k + 1].min(hi));
            if a < b {
                h += piece(k, a, b);
            }
        }
        sign * h
    }
}

impl Beam {
    /// Number of elastic coordinates `n_q = bending.len() * shapes.functions.len()`.
    pub fn n_q(&self) -> usize {
        self.bending.len() * self.shapes.functions.len()
    }
    /// Mass `m_s = rho A l` (kg), eq. (83); the mean `rho A` of a `section_table`.
    pub fn mass(&self) -> f64 {
        self.density * self.area * self.length
    }
}

/// Direction of the bending displacement `u_s`, in body axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BendDir {
    /// `u_y`: bending in the x-y plane, stiffness `E I_z`, rotation about z is `+du_y/dx`.
    Y,
    /// `u_z`: bending in the x-z plane, stiffness `E I_y`, rotation about y is `-du_z/dx`.
    Z,
}

/// The admissible functions of a beam.
#[derive(Debug, Clone)]
pub struct ShapeSet {
    /// How the functions of `z in [0, 1]` are laid on the beam (see [`Halves`]).
    pub halves: Halves,
    /// The functions, each a linear combination of beam functions.
    pub functions: Vec<ShapeCombo>,
}

/// How shape functions of `z in [0, 1]` (clamped at `z = 0`) map onto `[xi_l, xi_r]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halves {
    /// The body-axes origin is at an end of the beam (`xi_l = 0` or `xi_r = 0`):
    /// `z = xi / xi_r` (or `xi / xi_l`), clamped at the origin.
    OneSided,
    /// The origin is inside: each half is a function of its half-length, clamped at the origin,
    /// and `phi(-xi) = -phi(xi)` (the paper's centre beam, Sec. VIII).
    Antisymmetric,
    /// The origin is inside, `phi(-xi) = +phi(xi)`.
    Symmetric,
}

/// One admissible function: `sum_k coef_k * family_k(index_k)` (quasi-comparison functions).
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeCombo {
    /// As written in the model file, e.g. `"CF1"` or `"CF1 + 0.5*CP1"`.
    pub label: String,
    pub terms: Vec<ShapeTerm>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeTerm {
    pub coef: f64,
    pub family: Family,
    /// 1-based mode index.
    pub index: usize,
}

/// The beam-function families of eq. (88).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Clamped-free: `cos(lambda) cosh(lambda) = -1`.
    ClampedFree,
    /// Clamped-pinned: `tan(lambda) = tanh(lambda)`.
    ClampedPinned,
}

/// A rigid body.
#[derive(Debug, Clone)]
pub struct Rigid {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in body axes (m).
    pub center_of_mass: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body axes (kg m^2), symmetric positive definite.
    pub inertia: Matrix3<f64>,
}

/// Initial state of one body.
#[derive(Debug, Clone)]
pub struct InitialState {
    /// 1-2-3 angles `theta_s` (rad), eq. (80).
    pub theta: Vector3<f64>,
    /// Body-axes angular velocity `omega_s` (rad/s).
    pub omega: Vector3<f64>,
    /// Root only: inertial position `R_1` of the body-axes origin (m). Zero for other bodies.
    pub position: Vector3<f64>,
    /// Root only: body-axes velocity `V_1` (m/s). Zero for other bodies.
    pub velocity: Vector3<f64>,
    /// Initial elastic coordinates `q_s` (m); empty means zero. Length `n_q` when given.
    pub q: Vec<f64>,
    /// Initial elastic velocities `p_s` (m/s); empty means zero.
    pub p: Vec<f64>,
}

/// A torquer (eq. 26b): a torque `axis * profile(t)` applied at `point` of `body`, body axes.
#[derive(Debug, Clone)]
pub struct Torquer {
    pub name: String,
    pub body: usize,
    /// Location in body axes (m). Matters for flexible bodies (`Psi^T m`, eq. 28c).
    pub point: Vector3<f64>,
    /// Unit axis in body axes.
    pub axis: Vector3<f64>,
    pub profile: Profile,
    /// Largest |torque| (N m) that `flexmb design` may command; `None` if the file gives none.
    pub max_torque: Option<f64>,
}

/// The target of a minimum-time maneuver (`[maneuver]`, designed by `flexmb design`).
#[derive(Debug, Clone, PartialEq)]
pub struct Maneuver {
    /// The torquer whose profile is designed (index into `Model::torquers`).
    pub torquer: usize,
    /// Targets per body; components not named are free.
    pub targets: Vec<ManeuverTarget>,
    /// Every body's angular velocity zero at the end (the default).
    pub at_rest: bool,
    /// Number of switches to design with; `None`: the fewest of `1..=max_switches` that reach
    /// the target.
    pub switches: Option<usize>,
    pub max_switches: usize,
}

/// The end state asked of one body (tree index).
#[derive(Debug, Clone, PartialEq)]
pub struct ManeuverTarget {
    pub body: usize,
    /// 1-2-3 angles at the end (rad).
    pub theta: Option<Vector3<f64>>,
    /// Body-axes angular velocity at the end (rad/s); overrides `at_rest` for this body.
    pub omega: Option<Vector3<f64>>,
}

/// A time profile (N m for torquers).
#[derive(Debug, Clone, PartialEq)]
pub enum Profile {
    /// `+amplitude` for `0 <= t <= switch`, `-amplitude` for `switch < t <= end`, 0 after.
    BangBang {
        amplitude: f64,
        switch: f64,
        end: f64,
    },
    /// Tabulated values; `t` strictly increasing; 0 outside `[t[0], t[last]]`.
    Table {
        t: Vec<f64>,
        value: Vec<f64>,
        interpolation: Interpolation,
    },
    /// Bang-bang with any number of switches (the minimum-time form designed by `flexmb
    /// design`): `+amplitude` on `[0, switches[0]]`, `-amplitude` up to `switches[1]`, and so on,
    /// alternating; 0 before 0 and after `end`. `switches` strictly increasing inside `(0, end)`.
    Switched {
        amplitude: f64,
        switches: Vec<f64>,
        end: f64,
    },
    /// The smoothed form of [`Profile::Switched`]: on each of its pieces a pulse of the piece's
    /// sign that rises from 0 over `ramp` seconds as a versine `(1 - cos(pi s / ramp)) / 2`, holds
    /// `amplitude`, and falls back to 0 the same way at the piece's end; torque and its rate are
    /// continuous. `ramp` is at most half the shortest piece.
    VersineSwitched {
        amplitude: f64,
        switches: Vec<f64>,
        end: f64,
        ramp: f64,
    },
    /// `base` plus torquer `index`'s input torque, set from outside between steps
    /// ([`Model::with_inputs`]; never read from a file). Its breakpoints, end and integral are
    /// those of `base` (the inputs are not known ahead).
    Input {
        base: Box<Profile>,
        inputs: std::sync::Arc<inputs::Inputs>,
        index: usize,
    },
}

/// The breakpoints of all torquer `profiles` and of a prescribed rotation `spin`, sorted, without
/// repeats: where an integrator step must end. One list for every solution and both paths.
pub fn profile_breakpoints<'a>(
    profiles: impl Iterator<Item = &'a Profile>,
    spin: Option<&SpinProfile>,
) -> Vec<f64> {
    let mut b: Vec<f64> = profiles.flat_map(|p| p.breakpoints()).collect();
    b.extend(spin.map(|s| s.breakpoints()).unwrap_or_default());
    b.sort_by(f64::total_cmp);
    b.dedup();
    b
}

/// The sign of piece `k` of a switched profile (`+1` on the first) and the ends of the pieces
/// `[0, s_1, .., s_n, end]`; shared by [`Profile::Switched`] and [`Profile::VersineSwitched`].
fn switched_pieces(switches: &[f64], end: f64) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
    let n = switches.len();
    (0..=n).map(move |k| {
        let a = if k == 0 { 0.0 } else { switches[k - 1] };
        let b = if k == n { end } else { switches[k] };
        (if k % 2 == 0 { 1.0 } else { -1.0 }, a, b)
    })
}

/// Index of the piece of a switched profile containing `t` in `[0, end]`: piece `k` is
/// `(s_k, s_{k+1}]` (the first also contains 0), as [`Profile::BangBang`] does at its switch.
fn switched_piece(switches: &[f64], t: f64) -> usize {
    switches.iter().take_while(|&&s| t > s).count()
}

/// The versine pulse of unit height on `[0, len]` with shoulders `w`: its value at `s` and its
/// integral over `[0, s]`.
fn versine_pulse(len: f64, w: f64, s: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let rise = |u: f64| 0.5 * (u - w / PI * (PI * u / w).sin());
    if s <= 0.0 {
        (0.0, 0.0)
    } else if s >= len {
        (0.0, len - w)
    } else if s < w {
        (0.5 * (1.0 - (PI * s / w).cos()), rise(s))
    } else if s > len - w {
        let u = len - s;
        (0.5 * (1.0 - (PI * u / w).cos()), len - w - rise(u))
    } else {
        (1.0, 0.5 * w + (s - w))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Piecewise linear between the points.
    Linear,
    /// Piecewise constant: `value[i]` on `[t[i], t[i+1])`.
    Hold,
}

impl Profile {
    /// Value at time `t`.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Profile::Input {
                base,
                inputs,
                index,
            } => base.value(t) + inputs.torque(*index),
            Profile::BangBang {
                amplitude,
                switch,
                end,
            } => {
                if t < 0.0 || t > *end {
                    0.0
                } else if t <= *switch {
                    *amplitude
                } else {
                    -*amplitude
                }
            }
            Profile::Table {
                t: ts,
                value,
                interpolation,
            } => {
                let n = ts.len();
                if n == 0 || t < ts[0] || t > ts[n - 1] {
                    return 0.0;
                }
                // NOTE: tables are short; a linear scan keeps this allocation-free and simple.
                let mut i = 0;
                while i + 1 < n && t >= ts[i + 1] {
                    i += 1;
                }
                if i + 1 == n {
                    return value[n - 1];
                }
                match interpolation {
                    Interpolation::Hold => value[i],
                    Interpolation::Linear => {
                        let w = (t - ts[i]) / (ts[i + 1] - ts[i]);
                        value[i] + w * (value[i + 1] - value[i])
                    }
                }
            }
            Profile::Switched {
                amplitude,
                switches,
                end,
            } => {
                if t < 0.0 || t > *end {
                    0.0
                } else if switched_piece(switches, t).is_multiple_of(2) {
                    *amplitude
                } else {
                    -*amplitude
                }
            }
            Profile::VersineSwitched {
                amplitude,
                switches,
                end,
                ramp,
            } => switched_pieces(switches, *end)
                .find(|&(_, a, b)| t >= a && t <= b)
                .map_or(0.0, |(sign, a, b)| {
                    sign * amplitude * versine_pulse(b - a, *ramp, t - a).0
                }),
        }
    }

    /// The same profile with every value multiplied by `k`.
    pub fn scaled(&self, k: f64) -> Profile {
        match self {
            // The file's profile is scaled; the input is what it is.
            Profile::Input {
                base,
                inputs,
                index,
            } => Profile::Input {
                base: Box::new(base.scaled(k)),
                inputs: inputs.clone(),
                index: *index,
            },
            Profile::BangBang {
                amplitude,
                switch,
                end,
            } => Profile::BangBang {
                amplitude: amplitude * k,
                switch: *switch,
                end: *end,
            },
            Profile::Table {
                t,
                value,
                interpolation,
            } => Profile::Table {
                t: t.clone(),
                value: value.iter().map(|v| v * k).collect(),
                interpolation: *interpolation,
            },
            Profile::Switched {
                amplitude,
                switches,
                end,
            } => Profile::Switched {
                amplitude: amplitude * k,
                switches: switches.clone(),
                end: *end,
            },
            Profile::VersineSwitched {
                amplitude,
                switches,
                end,
                ramp,
            } => Profile::VersineSwitched {
                amplitude: amplitude * k,
                switches: switches.clone(),
                end: *end,
                ramp: *ramp,
            },
        }
    }

    /// Times at which the profile or its slope jumps; an integrator step must not straddle them.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Profile::Input { base, .. } => base.breakpoints(),
            Profile::BangBang { switch, end, .. } => vec![0.0, *switch, *end],
            Profile::Table { t, .. } => t.clone(),
            Profile::Switched { switches, end, .. } => std::iter::once(0.0)
                .chain(switches.iter().copied())
                .chain(std::iter::once(*end))
                .collect(),
            // The pulses' ends and their shoulders' ends (where the torque's second derivative
            // jumps).
            Profile::VersineSwitched {
                switches,
                end,
                ramp,
                ..
            } => switched_pieces(switches, *end)
                .flat_map(|(_, a, b)| [a, a + ramp, b - ramp, b])
                .collect(),
        }
    }

    /// The time after which the profile is 0 for good (s): the end of a bang-bang or switched
    /// one, and for a table the point after its last nonzero value (the last point if that
    /// value is not 0: the table is 0 beyond it), so that a zero tail does not count; 0 for a
    /// table of zeros.
    pub fn active_until(&self) -> f64 {
        match self {
            Profile::Input { base, .. } => base.active_until(),
            Profile::BangBang { end, .. }
            | Profile::Switched { end, .. }
            | Profile::VersineSwitched { end, .. } => *end,
            Profile::Table { t, value, .. } => match value.iter().rposition(|&v| v != 0.0) {
                None => 0.0,
                Some(k) => t[(k + 1).min(t.len() - 1)],
            },
        }
    }

    /// `int_0^t value(s) ds`, exact for both kinds (used to check momentum against the impulse).
    pub fn integral(&self, t: f64) -> f64 {
        match self {
            Profile::Input { base, .. } => base.integral(t),
            Profile::BangBang {
                amplitude,
                switch,
                end,
            } => {
                let a = t.clamp(0.0, *switch);
                let b = t.clamp(*switch, *end) - *switch;
                amplitude * (a - b)
            }
            Profile::Table {
                t: ts,
                value,
                interpolation,
            } => {
                let mut acc = 0.0;
                for i in 0..ts.len().saturating_sub(1) {
                    let (t0, t1) = (ts[i], ts[i + 1]);
                    if t <= t0 {
                        break;
                    }
                    let te = t.min(t1);
                    acc += match interpolation {
                        Interpolation::Hold => value[i] * (te - t0),
                        Interpolation::Linear => {
                            let slope = (value[i + 1] - value[i]) / (t1 - t0);
                            value[i] * (te - t0) + 0.5 * slope * (te - t0).powi(2)
                        }
                    };
                }
                acc
            }
            Profile::Switched {
                amplitude,
                switches,
                end,
            } => switched_pieces(switches, *end)
                .map(|(sign, a, b)| sign * amplitude * (t.clamp(a, b) - a))
                .sum(),
            Profile::VersineSwitched {
                amplitude,
                switches,
                end,
                ramp,
            } => switched_pieces(switches, *end)
                .map(|(sign, a, b)| sign * amplitude * versine_pulse(b - a, *ramp, t - a).1)
                .sum(),
        }
    }
}

/// A point force actuator (eq. 26a): force `direction * f(t)` at `point` of `body`, body axes.
#[derive(Debug, Clone)]
pub struct Actuator {
    pub name: String,
    pub body: usize,
    /// Location in body axes (m).
    pub point: Vector3<f64>,
    /// Location as a beam coordinate, if it was given that way.
    pub xi: Option<f64>,
    /// Unit direction in body axes.
    pub direction: Vector3<f64>,
    /// Feedback gain of this actuator (N s/m), overriding `Control::gain`.
    pub gain: Option<f64>,
}

/// The feedback law of the actuators.
#[derive(Debug, Clone, PartialEq)]
pub struct Control {
    pub law: ControlLaw,
    /// Default gain for every actuator (N s/m for direct velocity feedback).
    pub gain: f64,
    /// Whether the feedback runs (the CLI's `--control on|off` overrides).
    pub enabled: bool,
}

/// `[control.lqr]`: the weights of the time-varying LQR on the first-order system (78),
/// `J = x1(T)^T Q x1(T) + int (x1^T Q x1 + u^T R u) dt`, `Q` diagonal on the elastic coordinates
/// only (the rigid-body perturbations are not all controllable by internal forces).
#[derive(Debug, Clone, PartialEq)]
pub struct LqrWeights {
    /// Weight of every elastic displacement `q` (1/m^2 in units of the cost, N^2 s... : J per m^2).
    pub q_elastic: f64,
    /// Weight of every elastic rate `p` (per (m/s)^2).
    pub q_rate: f64,
    /// Weight of every actuator force (per N^2).
    pub r: f64,
    /// End of the horizon (s); default the simulation's `t_end`.
    pub horizon: Option<f64>,
    /// Whether the feedforward that rejects the disturbance `d_1` of (78) is applied.
    pub feedforward: bool,
    /// Step of the gain table (s).
    pub step: f64,
    /// What `q_elastic` and `q_rate` weigh: every coordinate alike, or the energies.
    pub weighting: LqrWeighting,
    /// Time past the horizon (s) from which the Riccati and adjoint equations are integrated
    /// backward, so that the gains over the run are not those of a closing horizon.
    pub tail: f64,
    /// `[control.observer]`: run the LQR on the estimate of a Kalman-Bucy observer of the
    /// model's sensors (output feedback, `observer`) instead of the true state.
    pub observer: Option<ObserverSettings>,
}

/// `[control.observer]`: the weights of the Kalman-Bucy observer (`observer`) and its
/// initial estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverSettings {
    /// Process noise intensity on every velocity row (default 1).
    pub process: f64,
    /// Noise variance of a velocity sensor, (m/s)^2 s (default 1e-4).
    pub velocity_noise: f64,
    /// Noise variance of an angle sensor, rad^2 s (default 1e-6).
    pub angle_noise: f64,
    /// Initial covariance of every state (default 1e-4).
    pub initial: f64,
    /// The initial estimate is the true initial first-order state plus this on every elastic
    /// coordinate (m; default 0: the observer starts on the true state).
    pub initial_error: f64,
}

/// What the LQR's state weight `Q` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LqrWeighting {
    /// `Q` diagonal: `q_elastic` on every elastic coordinate, `q_rate` on every elastic rate.
    Diagonal,
    /// `x^T Q x = 2 q_elastic U + 2 q_rate T`: `U = sum 1/2 q^T K_qq q` the strain energy and `T`
    /// the kinetic energy of the first-order velocities, `1/2 nu^T M nu` with the free-joint mass
    /// matrix (frame-independent: the body axes' rates and the elastic rates together).
    Energy,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlLaw {
    /// No feedback: actuators apply no force.
    None,
    /// Direct velocity feedback, eq. (87): `f = -gain * (elastic velocity at the actuator, along
    /// its direction)`.
    DirectVelocityFeedback,
    /// Time-varying LQR on the first-order system (78) with disturbance feedforward
    /// (`lqr`).
    Lqr,
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// End time (s); the run starts at 0.
    pub t_end: f64,
    /// Output step (s): one `states.csv` row every `output_step`.
    pub output_step: f64,
    pub integrator: IntegratorKind,
    /// Relative tolerance of adaptive integrators (default 1e-8).
    pub rtol: f64,
    /// Absolute tolerance of adaptive integrators (default `rtol * 1e-2`).
    pub atol: f64,
    /// Step of fixed-step integrators (s); default `output_step / 10`.
    pub dt: f64,
    /// The first-order synthesis of `--solution perturbed` (default: the paper's).
    pub first_order: FirstOrderForm,
    /// Adds the centrifugal (geometric) stiffening of every beam, `K_g(omega)` (see
    /// `Integrals::k_g` and docs/derivation.md), to the nonlinear and first-order solutions.
    pub geometric_stiffening: bool,
    /// A uniform gravity field `g` (m/s^2, inertial axes; zero by default) on every mass
    /// element, its elastic displacement included: the force `dm C_s g` in body axes.
    pub gravity: Vector3<f64>,
}

/// Which first-order kinematical synthesis a perturbed run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FirstOrderForm {
    /// Eq. (59) as written: the joints' rotation perturbations are held at zero.
    Paper,
    /// Every body keeps its own rotation perturbation (free hinges, as the nonlinear model).
    FreeJoint,
}

impl FirstOrderForm {
    /// The form of that name: `paper`, or `free_joint` (the model file's spelling) or
    /// `free-joint` (the command line's).
    pub fn from_name(name: &str) -> Option<FirstOrderForm> {
        match name {
            "paper" => Some(FirstOrderForm::Paper),
            "free_joint" | "free-joint" => Some(FirstOrderForm::FreeJoint),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegratorKind {
    /// Classical fixed-step Runge-Kutta of order 4.
    Rk4,
    /// Adaptive Dormand-Prince 5(4).
    Dp45,
    /// Adaptive Dormand-Prince 8(5,3), DOP853.
    Dop853,
    /// Implicit, L-stable TR-BDF2 (Hosea & Shampine), adaptive, for stiff scenes.
    TrBdf2,
    /// Implicit, L-stable ESDIRK4(3)6L[2]SA (Kennedy & Carpenter), adaptive order 4, for stiff
    /// scenes at tighter tolerances.
    Esdirk4,
    /// Exponential time differencing RK4 (Cox & Matthews), fixed step: the linear part at the
    /// start of the run is integrated exactly, so the step need not resolve the elastic modes.
    Etdrk4,
}

impl IntegratorKind {
    /// Whether the method steps at a fixed `dt` (RK4, ETDRK4) rather than by a tolerance.
    pub fn is_fixed_step(self) -> bool {
        matches!(self, IntegratorKind::Rk4 | IntegratorKind::Etdrk4)
    }

    /// Whether the method solves implicit stage equations (TR-BDF2, ESDIRK4).
    pub fn is_implicit(self) -> bool {
        matches!(self, IntegratorKind::TrBdf2 | IntegratorKind::Esdirk4)
    }

    /// Every method, in the order the docs list them.
    pub const ALL: [IntegratorKind; 6] = [
        IntegratorKind::Rk4,
        IntegratorKind::Dp45,
        IntegratorKind::Dop853,
        IntegratorKind::TrBdf2,
        IntegratorKind::Esdirk4,
        IntegratorKind::Etdrk4,
    ];

    /// The method of a name (`"dop853"`), as [`IntegratorKind::name`] gives it.
    pub fn from_name(name: &str) -> Option<IntegratorKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Rk4 => "rk4",
            IntegratorKind::Dp45 => "dp45",
            IntegratorKind::Dop853 => "dop853",
            IntegratorKind::TrBdf2 => "trbdf2",
            IntegratorKind::Esdirk4 => "esdirk4",
            IntegratorKind::Etdrk4 => "etdrk4",
        }
    }
}

impl Body {
    /// Number of elastic coordinates (0 for rigid bodies).
    pub fn n_q(&self) -> usize {
        match &self.kind {
            BodyKind::Beam(b) => b.n_q(),
            BodyKind::Rigid(_) => 0,
            BodyKind::Modal(m) => m.n_q(),
        }
    }
}

impl Profile {
    /// Value at `t` on the piece of the profile that contains `t_ref`.
    ///
    /// An integrator step lies between two breakpoints; evaluating every stage on the piece of the
    /// step's midpoint gives the one-sided limit at the step's ends, so a step that starts exactly
    /// at a torque switch sees the new torque, not the old one.
    #[inline]
    pub fn value_on_piece(&self, t: f64, t_ref: f64) -> f64 {
        match self {
            Profile::Input {
                base,
                inputs,
                index,
            } => base.value_on_piece(t, t_ref) + inputs.torque(*index),
            Profile::BangBang { .. } | Profile::Switched { .. } => self.value(t_ref),
            // Continuous: the value at `t` itself.
            Profile::VersineSwitched { .. } => self.value(t),
            Profile::Table {
                t: ts,
                value,
                interpolation,
            } => {
                let n = ts.len();
                if n == 0 || t_ref < ts[0] || t_ref > ts[n - 1] {
                    return 0.0;
                }
                if n == 1 {
                    return value[0];
                }
                // The piece `[ts[i], ts[i+1]]` holding `t_ref` (the last one if `t_ref` is its
                // end): a binary search, as the rhs asks for it at every stage.
                let i = ts[1..n - 1].partition_point(|&s| s <= t_ref);
                match interpolation {
                    Interpolation::Hold => value[i],
                    Interpolation::Linear => {
                        let w = (t - ts[i]) / (ts[i + 1] - ts[i]);
                        value[i] + w * (value[i + 1] - value[i])
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Interpolation, Profile};

    /// `value_on_piece` finds its piece by a binary search; `value` by its own linear scan. On
    /// an uneven table of 40 points they agree inside every piece, at every knot but the last
    /// (which `value_on_piece` takes as the end of the last piece), and `value_on_piece` with
    /// `t_ref` at a piece's midpoint gives that piece's one-sided limit at its ends.
    #[test]
    fn a_table_is_read_on_the_piece_that_holds_the_reference_time() {
        let ts: Vec<f64> = (0..40)
            .map(|k| 0.1 * k as f64 + 0.003 * (k * k) as f64)
            .collect();
        let vs: Vec<f64> = (0..40).map(|k| ((7 * k) % 11) as f64 - 5.0).collect();
        for interpolation in [Interpolation::Hold, Interpolation::Linear] {
            let p = Profile::Table {
                t: ts.clone(),
                value: vs.clone(),
                interpolation,
            };
            for k in 0..ts.len() - 1 {
                let (a, b) = (ts[k], ts[k + 1]);
                for u in [0.0, 0.25, 0.5, 0.9] {
                    let t = a + u * (b - a);
                    assert_eq!(
                        p.value_on_piece(t, t),
                        p.value(t),
                        "{interpolation:?} t = {t}"
                    );
                }
                let mid = 0.5 * (a + b);
                let end = match interpolation {
                    Interpolation::Hold => vs[k],
                    Interpolation::Linear => vs[k + 1],
                };
                assert!((p.value_on_piece(b, mid) - end).abs() < 1e-12, "{k}");
                assert_eq!(p.value_on_piece(a, mid), vs[k], "{k}");
            }
            assert_eq!(p.value_on_piece(-1.0, -1.0), 0.0);
            assert_eq!(p.value_on_piece(9.9, 9.9), 0.0);
        }
    }
}
