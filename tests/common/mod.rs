//! Helpers shared by the root tests of the generated path: deterministic random states on a
//! scene's manifold, relative differences, and the generic-vs-generated trajectory comparison.
#![allow(dead_code)] // each test binary uses a part

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::FirstOrderForm;
use flexmb_runtime::generated::SceneFactory;
use flexmb_runtime::integrate::{integrate, Settings, Stats};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;

/// A deterministic pseudo-random number stream in [-1, 1).
pub fn stream(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

pub fn rel_inf(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

pub fn model_of(f: &(dyn SceneFactory + Sync)) -> Model {
    flexmb::generated::built_model(f).expect("shipped model is valid")
}

/// The out-of-plane entries of a planar scene's 3 + 3 n_rot rigid positions (`R_z`, and
/// `theta_1`, `theta_2` or `beta_x`, `beta_y` of each of `n_rot` rotations).
pub fn out_of_plane(n_rot: usize) -> Vec<usize> {
    let mut v = vec![2];
    for s in 0..n_rot {
        v.extend([3 + 3 * s, 4 + 3 * s]);
    }
    v
}

/// A random perturbed state `[x0; x1]` with the entries the scene holds at zero set to zero:
/// the zero-order state (angles below 1 rad, rates of order 1) and a first-order state (small
/// rotations, elastic coordinates of a few cm) with `n_rot` rotation perturbations.
pub fn random_perturbed_state(model: &Model, form: FirstOrderForm, seed: u64) -> Vec<f64> {
    let nl = Nonlinear::new(model);
    let nb = model.bodies.len();
    let nqt = nl.layout.n_q_total();
    let n_rot = match form {
        FirstOrderForm::FreeJoint => nb,
        FirstOrderForm::Paper => 1,
    };
    let np0 = 3 + 3 * nb;
    let np1 = 3 + 3 * n_rot + nqt;
    let mut r = stream(seed);
    let mut x: Vec<f64> = (0..2 * np0)
        .map(|i| if i % np0 < 3 { 3.0 } else { 0.8 } * r())
        .collect();
    x.extend((0..2 * np1).map(|i| if i % np1 < 3 + 3 * n_rot { 0.1 } else { 0.02 } * r()));
    let planar = model.is_planar();
    for i in out_of_plane(nb) {
        if planar {
            x[i] = 0.0;
            x[np0 + i] = 0.0;
        }
    }
    // A fixed root holds its V_1 and omega_1 at rest, a prescribed root rotation holds them but
    // its spin rate omega_1z (ZeroOrder's held velocities).
    if model.bodies[0].fixed {
        for i in 0..6 {
            x[np0 + i] = 0.0;
        }
    } else if model.prescribed.is_some() {
        for i in 0..5 {
            x[np0 + i] = 0.0;
        }
    }
    // First order: the nonlinear model's locked velocities (a fixed root, a planar scene's
    // out-of-plane rates) of the bodies that have their own rotation in this form.
    for &i in &nl.locked {
        if i < 3 + 3 * n_rot {
            x[2 * np0 + np1 + i] = 0.0;
        }
    }
    if planar {
        for i in out_of_plane(n_rot) {
            x[2 * np0 + i] = 0.0;
        }
    }
    x
}

/// A random nonlinear state with the held entries at zero.
pub fn random_nonlinear_state(model: &Model, nl: &Nonlinear, seed: u64) -> Vec<f64> {
    let np = nl.layout.n_pos();
    let nb = model.bodies.len();
    let mut r = stream(seed);
    let mut x: Vec<f64> = (0..2 * np)
        .map(|i| {
            let j = i % np;
            r() * if j < 3 {
                3.0
            } else if j < 3 + 3 * nb {
                0.8
            } else {
                0.03
            }
        })
        .collect();
    for &i in &nl.locked {
        x[np + i] = 0.0;
    }
    if model.is_planar() {
        for i in out_of_plane(nb) {
            x[i] = 0.0;
        }
    }
    x
}

/// Both dynamics from `x0` over `grid` with `settings`: the largest difference of the sampled
/// states, `|a - b| / (1 + |a|)`, and each run's statistics (`a`: the first, the reference).
pub fn trajectory_difference(
    a: &mut dyn Dynamics,
    b: &mut dyn Dynamics,
    x0: &[f64],
    grid: &[f64],
    settings: &Settings,
) -> (f64, Vec<Vec<f64>>, Stats, Stats) {
    let (ra, sa) = trajectory(a, x0, grid, settings);
    let (rb, sb) = trajectory(b, x0, grid, settings);
    (largest_relative_difference(&ra, &rb), ra, sa, sb)
}

/// The states of `d` from `x0` on `grid`, and the run's statistics.
pub fn trajectory(
    d: &mut dyn Dynamics,
    x0: &[f64],
    grid: &[f64],
    settings: &Settings,
) -> (Vec<Vec<f64>>, Stats) {
    let mut out = Vec::new();
    let stats = integrate(d, x0, grid, settings, &mut |_, x| {
        out.push(x.to_vec());
        Ok(())
    })
    .unwrap();
    (out, stats)
}

/// `max |a - b| / (1 + |a|)` over the samples of two runs and their components.
pub fn largest_relative_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(xa, xb)| {
            xa.iter()
                .zip(xb)
                .map(|(u, v)| (u - v).abs() / (1.0 + u.abs()))
        })
        .fold(0.0f64, f64::max)
}

/// Whether `f`'s model has output feedback (`[control.observer]`): a law with a state, so that
/// its scenes carry `[plant; x^]` (tests/generated_observer.rs). The tests over every shipped
/// model that run the model's law on plant-sized states leave it out: its generated equations are
/// those of the model it adds the observer to (models/control/three_beam_observer.toml:
/// three_beam_lqr.toml's, the same scene; generated_observer.rs checks that they agree), which
/// they run.
pub fn has_observer(f: &(dyn SceneFactory + Sync)) -> bool {
    model_of(f)
        .lqr
        .as_ref()
        .is_some_and(|l| l.observer.is_some())
}

/// A CSV file of `flexmb`'s output: the header's names and the rows' numbers.
pub fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `flexmb ARGS --out OUT` from the repository's root; panics with its output unless it
/// succeeds; its stdout.
pub fn run_ok(args: &[&str], out: &std::path::Path) -> String {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_flexmb"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{args:?}\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

/// A system whose right-hand side is off by a relative `eps` in every component (a fixed
/// pseudo-random sign per component): what a right-hand side that agrees with it to `eps` can do
/// to a trajectory, the yardstick of a comparison on the same fixed steps.
pub struct Jittered(pub Box<dyn Dynamics>, pub f64);

impl Dynamics for Jittered {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(
        &mut self,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
    ) -> Result<(), flexmb_runtime::dynamics::DynamicsError> {
        self.0.rhs(t, x, dx)?;
        for (i, v) in dx.iter_mut().enumerate() {
            let sign = if (i.wrapping_mul(2654435761) >> 7) & 1 == 0 {
                1.0
            } else {
                -1.0
            };
            *v *= 1.0 + sign * self.1;
        }
        Ok(())
    }
    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.0.begin_segment(t_start, t_end)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.breakpoints()
    }
    fn attitude_angles(&self) -> Vec<(String, usize)> {
        self.0.attitude_angles()
    }
    fn state_name(&self, i: usize) -> String {
        self.0.state_name(i)
    }
}

/// `text`, a model file, with other numbers and another name: every length, section, density,
/// modulus, mass, inertia, centre of mass and hinge point scaled by its own factor in
/// [0.85, 1.15] (one factor for a body's three principal moments; a hinge's `hinge_xi` by one
/// in [0.85, 1], so that it stays on its beam), drawn from `seed`; what is zero stays zero, so
/// the copy has the file's zero-order structure.
pub fn with_other_numbers(text: &str, seed: u64) -> String {
    edited_numbers(text, seed, true)
}

/// [`with_other_numbers`] with the hinges kept in place: the copy has the file's structure in
/// every solution. (A hinge moved along its parent beam moves off a node of the beam's
/// functions, where `Phi_p(L_pq)` has an exact zero: another structure for the nonlinear
/// family.)
pub fn with_other_sections(text: &str, seed: u64) -> String {
    edited_numbers(text, seed, false)
}

fn edited_numbers(text: &str, seed: u64, move_hinges: bool) -> String {
    const SCALED: [&str; 11] = [
        "length",
        "diameter",
        "density",
        "youngs_modulus",
        "mass",
        "area",
        "iy",
        "iz",
        "inertia_diag",
        "center_of_mass",
        "hinge",
    ];
    fn edit(v: &mut toml::Value, key: &str, r: &mut dyn FnMut() -> f64, hinges: bool) {
        let scaled = |key: &str| SCALED.contains(&key) && (hinges || key != "hinge");
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t.iter_mut() {
                    edit(v, k, r, hinges)
                }
            }
            // One factor for the principal moments, so that they stay a rigid body's.
            toml::Value::Array(a) if key == "inertia_diag" => {
                let f = 1.0 + 0.15 * r();
                a.iter_mut().for_each(|v| {
                    if let Some(x) = v.as_float() {
                        *v = toml::Value::Float(x * f)
                    } else if let Some(i) = v.as_integer() {
                        *v = toml::Value::Float(i as f64 * f)
                    }
                })
            }
            toml::Value::Array(a) => a.iter_mut().for_each(|v| edit(v, key, r, hinges)),
            toml::Value::Float(x) if scaled(key) => *x *= 1.0 + 0.15 * r(),
            toml::Value::Integer(i) if scaled(key) && *i != 0 => {
                let scaled = *i as f64 * (1.0 + 0.15 * r());
                *v = toml::Value::Float(scaled)
            }
            toml::Value::Float(x) if hinges && key == "hinge_xi" => *x *= 0.925 + 0.075 * r(),
            _ => {}
        }
    }
    let mut doc: toml::Value = toml::from_str(text).expect("a model file is TOML");
    let mut r = stream(seed);
    edit(&mut doc, "", &mut r, move_hinges);
    if let Some(toml::Value::String(name)) = doc.get_mut("name") {
        name.push_str("_copy");
    }
    toml::to_string(&doc).expect("TOML writes back")
}
