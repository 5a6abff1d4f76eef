//! Modal bodies (`kind = "modal"`, finite-element data) against the uniform beam: the lumped
//! data of an Euler-Bernoulli finite-element model written here (Hermite elements, lumped
//! masses, the rotations condensed out) approach the beam's clamped frequencies and its motion
//! on a turning hub as the mesh is refined; and the file's errors.

use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::DMatrix;
use std::path::Path;

const LENGTH: f64 = 3.0;
const RHO_A: f64 = 2700.0 * 1.256_637_061_435_917e-3; // a 40 mm aluminium rod, kg/m
const EI: f64 = 70e9 * 1.256_637_061_435_917e-7; // N m^2

/// The modal data (JSON) of a clamped-free beam along x bending in y: `n` Hermite elements,
/// lumped masses `rho A h` (half at the ends, the clamped node included, which no mode moves),
/// the nodal rotations condensed out (they carry no mass), the first `keep` modes.
fn fe_beam_json(n: usize, keep: usize) -> String {
    let h = LENGTH / n as f64;
    // Free dofs (w_i, theta_i) of nodes 1..=n.
    let dofs = 2 * n;
    let mut k = DMatrix::<f64>::zeros(dofs, dofs);
    let c = EI / h.powi(3);
    let ke = [
        [12.0, 6.0 * h, -12.0, 6.0 * h],
        [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
        [-12.0, -6.0 * h, 12.0, -6.0 * h],
        [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
    ];
    for e in 0..n {
        for i in 0..4 {
            for j in 0..4 {
                let (gi, gj) = (2 * e + i, 2 * e + j);
                if gi >= 2 && gj >= 2 {
                    k[(gi - 2, gj - 2)] += c * ke[i][j];
                }
            }
        }
    }
    // Condense the rotations: K* = K_ww - K_wt K_tt^-1 K_tw, theta = -K_tt^-1 K_tw w.
    let w: Vec<usize> = (0..n).map(|i| 2 * i).collect();
    let t: Vec<usize> = (0..n).map(|i| 2 * i + 1).collect();
    let sub = |r: &[usize], c: &[usize]| DMatrix::from_fn(r.len(), c.len(), |i, j| k[(r[i], c[j])]);
    let (kww, kwt, ktt) = (sub(&w, &w), sub(&w, &t), sub(&t, &t));
    let ktt_inv = ktt.try_inverse().unwrap();
    let kc = &kww - &kwt * &ktt_inv * kwt.transpose();
    let masses: Vec<f64> = (1..=n)
        .map(|i| if i == n { 0.5 } else { 1.0 } * RHO_A * h)
        .collect();
    // M^-1/2 K M^-1/2, symmetric.
    let s = DMatrix::from_fn(n, n, |i, j| kc[(i, j)] / (masses[i] * masses[j]).sqrt());
    let eig = ((&s + s.transpose()) * 0.5).symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut nodes = vec![format!(
        "{{\"name\": \"n0\", \"position\": [0.0, 0.0, 0.0], \"mass\": {}}}",
        0.5 * RHO_A * h
    )];
    for i in 1..=n {
        let name = if i == n {
            "tip".to_string()
        } else {
            format!("n{i}")
        };
        // The section's torsional inertia about x (no mode turns a node about x).
        let jx = 2.0 * 2700.0 * 1.256_637_061_435_917e-7 * h * masses[i - 1] / (RHO_A * h);
        nodes.push(format!(
            "{{\"name\": \"{name}\", \"position\": [{}, 0.0, 0.0], \"mass\": {}, \
             \"inertia\": [[{jx}, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}}",
            i as f64 * h,
            masses[i - 1]
        ));
    }
    let mut modes = Vec::new();
    for &m in order.iter().take(keep) {
        let wv: Vec<f64> = (0..n)
            .map(|i| eig.eigenvectors[(i, m)] / masses[i].sqrt())
            .collect();
        let th = -(&ktt_inv * kwt.transpose()) * nalgebra::DVector::from_column_slice(&wv);
        let trans: Vec<String> = std::iter::once("[0.0, 0.0, 0.0]".to_string())
            .chain(wv.iter().map(|v| format!("[0.0, {v}, 0.0]")))
            .collect();
        let rot: Vec<String> = std::iter::once("[0.0, 0.0, 0.0]".to_string())
            .chain(th.iter().map(|v| format!("[0.0, 0.0, {v}]")))
            .collect();
        modes.push(format!(
            "{{\"frequency\": {}, \"translation\": [{}], \"rotation\": [{}]}}",
            eig.eigenvalues[m].sqrt(),
            trans.join(", "),
            rot.join(", ")
        ));
    }
    format!(
        "{{\"nodes\": [{}],\n\"modes\": [{}]}}\n",
        nodes.join(", "),
        modes.join(",\n")
    )
}

/// A rigid hub turned by a bang-bang torque, carrying an arm on a free hinge: `arm` is the
/// arm's `[[body]]` table after its name.
fn hub_with(arm: &str) -> String {
    format!(
        r#"
[simulation]
t_end = 3.0
output_step = 0.05
[[body]]
name = "hub"
kind = "rigid"
mass = 20.0
inertia_diag = [2.0, 2.0, 2.0]
[[body]]
name = "arm"
parent = "hub"
hinge = [0.4, 0.0, 0.0]
{arm}
[[torquer]]
name = "spin"
body = "hub"
axis = [0.0, 0.0, 1.0]
profile = {{ kind = "bang_bang", amplitude = 20.0, switch = 1.0, end = 2.0 }}
"#
    )
}

const BEAM_ARM: &str = r#"kind = "beam"
length = 3.0
diameter = 0.04
density = 2700.0
youngs_modulus = 70e9
shape_functions = ["CF1", "CF2", "CF3"]"#;

/// The arm's tip (inertial y) over the run of `text` (nonlinear solution).
fn tip_history(text: &str, file: &Path) -> Vec<f64> {
    let m = Model::from_str(text, file).unwrap_or_else(|e| panic!("{e}"));
    let mut sol = Solution::try_new(&m, SolutionKind::Nonlinear, &Options::default()).unwrap();
    let mut out = Vec::new();
    let observer = &sol.observer;
    integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &output_grid(3.0, 0.05),
        &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0),
        &mut |_, x| {
            out.push(observer.snapshot(x)[1].tip.y);
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    out
}

#[test]
fn a_beam_as_fe_modal_data_approaches_the_uniform_beam_as_the_mesh_is_refined() {
    let dir = tempfile::tempdir().unwrap();
    let model_file = dir.path().join("hub_arm.toml");
    let beam_tip = tip_history(&hub_with(BEAM_ARM), &model_file);
    let exact = [
        1.875_104_068_711_96_f64,
        4.694_091_132_974_17,
        7.854_757_438_237_61,
    ]
    .map(|l| l * l * (EI / (RHO_A * LENGTH.powi(4))).sqrt());
    let mut last = (f64::INFINITY, f64::INFINITY);
    // 6, 12, 24, 48 elements: 6.7e-2, 1.8e-2, 4.5e-3, 1.1e-3 off the frequencies and 4.3e-2,
    // 1.1e-2, 2.6e-3, 5.9e-4 of its range off the tip path.
    for n in [6, 12, 24, 48] {
        std::fs::write(dir.path().join("arm.json"), fe_beam_json(n, 3)).unwrap();
        let text = hub_with("kind = \"modal\"\nfile = \"arm.json\"");
        let m = Model::from_str(&text, &model_file).unwrap_or_else(|e| panic!("{e}"));
        let ig = Integrals::of_body(&m.bodies[1]);
        let w = ig.natural_frequencies();
        let e_freq = (0..3)
            .map(|k| (w[k] - exact[k]).abs() / exact[k])
            .fold(0.0, f64::max);
        let tip = tip_history(&text, &model_file);
        let scale = beam_tip.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let e_tip = (tip.iter().zip(&beam_tip))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / scale;
        println!(
            "{n} elements: mass {:.6} kg (beam {:.6}), frequencies {:.6e} off the beam's, tip path \
             {e_tip:.3e} of its range off the uniform beam's",
            ig.mass,
            RHO_A * LENGTH,
            e_freq
        );
        assert!((ig.mass - RHO_A * LENGTH).abs() < 1e-12 * ig.mass);
        // Lumped masses converge at second order: each halving of h divides both by about 4.
        assert!(
            e_freq < last.0 / 3.5 && e_tip < last.1 / 3.5,
            "{n}: {e_freq} {e_tip} after {last:?}"
        );
        last = (e_freq, e_tip);
    }
    assert!(last.0 < 2e-3 && last.1 < 1e-3, "{last:?}");
}

/// `text` with the modal arm reading `json`, as a model file in a temporary folder: its error.
fn error_of(json: &str, arm: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.json"), json).unwrap();
    let file = dir.path().join("m.toml");
    let text = hub_with(arm);
    match Model::from_str(&text, &file) {
        Ok(_) => panic!("accepted: {json}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_modal_files_get_errors_that_name_the_file_the_place_and_the_fix() {
    let good = fe_beam_json(4, 2);
    let arm = "kind = \"modal\"\nfile = \"arm.json\"";
    let t = good.find("\"translation\": [").unwrap();
    let short = format!(
        "{}{}",
        &good[..t],
        good[t..].replacen("[0.0, 0.0, 0.0], ", "", 1)
    );
    let cases = [
        (
            good.replacen("\"mass\": ", "\"mass\": -", 1),
            arm.to_string(),
            "node 0 (`n0`): the mass must be positive",
        ),
        (
            short,
            arm.to_string(),
            "mode 0: `translation` has 4 entries, but there are 5 nodes",
        ),
        (
            good.clone(),
            format!("{arm}\ntip_node = \"end\""),
            "has no node named `end`",
        ),
        (
            good.clone(),
            format!("{arm}\nmodes = 3"),
            "has 2 modes, but the body keeps 3",
        ),
    ];
    for (json, arm, phrase) in cases {
        let e = error_of(&json, &arm);
        assert!(
            e.contains(phrase) && e.contains("arm.json") && e.contains("fix:"),
            "{phrase}: {e}"
        );
    }
    // Two modes that are not mass-orthogonal: the second made the first plus itself.
    let m0 = good.find("{\"frequency\"").unwrap();
    let m1 = good[m0 + 1..].find("{\"frequency\"").unwrap() + m0 + 1;
    let first = &good[m0..m1 - 2];
    let skewed = format!(
        "{}{},\n{}]}}\n",
        &good[..m0],
        first,
        first.replacen("\"frequency\": ", "\"frequency\": 1", 1)
    );
    let e = error_of(&skewed, arm);
    assert!(e.contains("modes 0 and 1 are not mass-orthogonal"), "{e}");
    // A point of a modal body is a node, and a node name must exist.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.json"), &good).unwrap();
    let text = hub_with(arm)
        + "[[actuator]]\nname = \"a\"\nbody = \"arm\"\nat_node = \"middle\"\ndirection = [0.0, 1.0, 0.0]\n";
    let e = Model::from_str(&text, dir.path().join("m.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("has no node named `middle`") && e.contains("fix:"),
        "{e}"
    );
    let text = hub_with(arm)
        + "[[actuator]]\nname = \"a\"\nbody = \"arm\"\nat = [1.0, 0.0, 0.0]\ndirection = [0.0, 1.0, 0.0]\n";
    let e = Model::from_str(&text, dir.path().join("m.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a point of the modal body `arm`"), "{e}");
}
