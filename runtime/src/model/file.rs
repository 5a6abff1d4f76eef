//! The raw model file: what serde reads from the TOML text, before any check.
//!
//! Every table denies unknown keys, so a typo is an error that lists the keys allowed there.
//! Nearly every key is optional here, wrapped in [`Spanned`] so that [`super::validate`] can
//! point at the offending value; required keys, ranges, kinds and references are checked there,
//! with messages that say which kind of body or profile takes a key. Lists are `Vec`s (not
//! fixed-size arrays) so that a wrong length is reported by the validator with the expected one.
//! The format is documented field by field in `docs/model-format.md`.

use serde::Deserialize;
use toml::Spanned;

/// A value together with its byte range in the file.
pub type S<T> = Spanned<T>;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModel {
    pub name: Option<S<String>>,
    pub simulation: Option<S<RawSimulation>>,
    #[serde(default)]
    pub body: Vec<S<RawBody>>,
    #[serde(default)]
    pub torquer: Vec<S<RawTorquer>>,
    #[serde(default)]
    pub actuator: Vec<S<RawActuator>>,
    pub control: Option<S<RawControl>>,
    /// `[[prescribed]]`: prescribed motion (see [`RawPrescribed`]).
    #[serde(default)]
    pub prescribed: Vec<S<RawPrescribed>>,
    pub maneuver: Option<S<RawManeuver>>,
}

/// `[simulation]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSimulation {
    pub t_end: Option<S<f64>>,
    pub output_step: Option<S<f64>>,
    pub integrator: Option<S<RawIntegrator>>,
    pub rtol: Option<S<f64>>,
    pub atol: Option<S<f64>>,
    pub dt: Option<S<f64>>,
    pub first_order: Option<S<RawFirstOrder>>,
    /// Centrifugal (geometric) stiffening of the beams.
    pub geometric_stiffening: Option<S<bool>>,
    /// A uniform gravity field, inertial axes (m/s^2).
    pub gravity: Option<S<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawFirstOrder {
    Paper,
    FreeJoint,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawIntegrator {
    Rk4,
    Dp45,
    Dop853,
    #[serde(rename = "trbdf2")]
    TrBdf2,
    #[serde(rename = "esdirk4")]
    Esdirk4,
    #[serde(rename = "etdrk4")]
    Etdrk4,
}

/// One `[[body]]`: the keys of every kind; the validator rejects those of the other kind.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBody {
    // Every kind.
    pub name: Option<S<String>>,
    pub kind: Option<S<RawKind>>,
    pub parent: Option<S<String>>,
    pub hinge_xi: Option<S<f64>>,
    pub hinge: Option<S<Vec<f64>>>,
    pub initial: Option<S<RawInitial>>,
    pub fixed: Option<S<bool>>,
    // Beams.
    pub length: Option<S<f64>>,
    pub diameter: Option<S<f64>>,
    pub area: Option<S<f64>>,
    pub iy: Option<S<f64>>,
    pub iz: Option<S<f64>>,
    pub density: Option<S<f64>>,
    pub youngs_modulus: Option<S<f64>>,
    pub xi: Option<S<Vec<f64>>>,
    pub bending: Option<S<Vec<S<RawBend>>>>,
    pub shape_functions: Option<S<Vec<S<String>>>>,
    pub halves: Option<S<RawHalves>>,
    pub damping_ratio: Option<S<RawRatio>>,
    pub section_table: Option<S<RawSectionTable>>,
    // Modal bodies (and, for a child of one, the node its hinge is at).
    pub file: Option<S<String>>,
    pub modes: Option<S<usize>>,
    pub tip_node: Option<S<String>>,
    pub hinge_node: Option<S<String>>,
    // Rigid bodies.
    pub mass: Option<S<f64>>,
    pub center_of_mass: Option<S<Vec<f64>>>,
    pub inertia: Option<S<Vec<Vec<f64>>>>,
    pub inertia_diag: Option<S<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawKind {
    Beam,
    Rigid,
    Modal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum RawBend {
    #[serde(rename = "y")]
    Y,
    #[serde(rename = "z")]
    Z,
}

/// `section_table = { xi = [..], rho_A = [..], EI = [..] }` (or `EIy` and `EIz` for `EI`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSectionTable {
    pub xi: Option<S<Vec<f64>>>,
    #[serde(rename = "rho_A")]
    pub rho_a: Option<S<Vec<f64>>>,
    #[serde(rename = "EI")]
    pub ei: Option<S<Vec<f64>>>,
    #[serde(rename = "EIy")]
    pub ei_y: Option<S<Vec<f64>>>,
    #[serde(rename = "EIz")]
    pub ei_z: Option<S<Vec<f64>>>,
    #[serde(rename = "rho_Iy")]
    pub rho_iy: Option<S<Vec<f64>>>,
    #[serde(rename = "rho_Iz")]
    pub rho_iz: Option<S<Vec<f64>>>,
}

/// `damping_ratio`: one ratio for every mode, or one per mode.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum RawRatio {
    One(f64),
    Each(Vec<f64>),
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawHalves {
    Antisymmetric,
    Symmetric,
}

/// `initial = { ... }` of a body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawInitial {
    pub theta: Option<S<Vec<f64>>>,
    pub theta_deg: Option<S<Vec<f64>>>,
    pub omega: Option<S<Vec<f64>>>,
    pub position: Option<S<Vec<f64>>>,
    pub velocity: Option<S<Vec<f64>>>,
    pub q: Option<S<Vec<f64>>>,
    pub p: Option<S<Vec<f64>>>,
}

/// One `[[torquer]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTorquer {
    pub name: Option<S<String>>,
    pub body: Option<S<String>>,
    pub at_xi: Option<S<f64>>,
    pub at: Option<S<Vec<f64>>>,
    pub at_node: Option<S<String>>,
    pub axis: Option<S<Vec<f64>>>,
    pub profile: Option<S<RawProfile>>,
    /// The torque limit `flexmb design` designs to (N m).
    pub max_torque: Option<S<f64>>,
}

/// `profile = { kind = ..., ... }`: the keys of every kind; the validator checks them per kind.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProfile {
    pub kind: Option<S<RawProfileKind>>,
    // bang_bang
    pub amplitude: Option<S<f64>>,
    pub switch: Option<S<f64>>,
    pub end: Option<S<f64>>,
    // table
    pub t: Option<S<Vec<f64>>>,
    pub value: Option<S<Vec<f64>>>,
    pub interpolation: Option<S<RawInterpolation>>,
    // switched, versine_switched
    pub switches: Option<S<Vec<f64>>>,
    // versine_switched
    pub ramp: Option<S<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawProfileKind {
    BangBang,
    Table,
    Switched,
    VersineSwitched,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawInterpolation {
    Linear,
    Hold,
}

/// One `[[actuator]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawActuator {
    pub name: Option<S<String>>,
    pub body: Option<S<String>>,
    pub at_xi: Option<S<f64>>,
    pub at: Option<S<Vec<f64>>>,
    pub at_node: Option<S<String>>,
    pub direction: Option<S<Vec<f64>>>,
    pub gain: Option<S<f64>>,
}

/// `[control]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawControl {
    pub law: Option<S<RawLaw>>,
    pub gain: Option<S<f64>>,
    pub enabled: Option<S<bool>>,
    pub force_limit: Option<S<f64>>,
    pub lqr: Option<S<RawLqr>>,
    pub observer: Option<S<RawObserver>>,
}

/// `[control.observer]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObserver {
    pub process: Option<S<f64>>,
    pub velocity_noise: Option<S<f64>>,
    pub angle_noise: Option<S<f64>>,
    pub initial: Option<S<f64>>,
    pub initial_error: Option<S<f64>>,
}

/// `[control.lqr]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLqr {
    pub q_elastic: Option<S<f64>>,
    pub q_rate: Option<S<f64>>,
    pub r: Option<S<f64>>,
    pub horizon: Option<S<f64>>,
    pub feedforward: Option<S<bool>>,
    pub step: Option<S<f64>>,
    pub weights: Option<S<RawLqrWeighting>>,
    pub tail: Option<S<f64>>,
}

/// `[control.lqr] weights`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawLqrWeighting {
    Diagonal,
    Energy,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawLaw {
    None,
    DirectVelocityFeedback,
    Lqr,
}

// ---------------------------------------------------------------------------------------------
// Prescribed motion

/// One `[[prescribed]]`: the body (the root) and its rotation about body z.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPrescribed {
    pub body: Option<S<String>>,
    pub rotation: Option<S<RawSpin>>,
}

/// `rotation = { kind = ..., ... }`: the keys of every kind; the validator checks them per kind.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpin {
    pub kind: Option<S<RawSpinKind>>,
    // spin_up, constant_rate
    pub rate: Option<S<f64>>,
    // spin_up
    pub duration: Option<S<f64>>,
    // rate_table
    pub t: Option<S<Vec<f64>>>,
    pub value: Option<S<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawSpinKind {
    SpinUp,
    ConstantRate,
    RateTable,
}

/// `[maneuver]`: the target of `flexmb design`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawManeuver {
    pub torquer: Option<S<String>>,
    pub at_rest: Option<S<bool>>,
    pub switches: Option<S<i64>>,
    pub max_switches: Option<S<i64>>,
    #[serde(default)]
    pub target: Vec<S<RawTarget>>,
}

/// One `[[maneuver.target]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTarget {
    pub body: Option<S<String>>,
    pub theta: Option<S<Vec<f64>>>,
    pub theta_deg: Option<S<Vec<f64>>>,
    pub omega: Option<S<Vec<f64>>>,
}
