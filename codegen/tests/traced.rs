//! The traced zero-order equations (57) against the runtime's own evaluation of them: the graph
//! the generator records from `Equations0::system` on the symbolic scalar, evaluated in `f64`
//! at the model's numbers, equals `Equations0::system` on `f64`; and the same graph at the
//! numbers of another model of the same structure (random lengths, sections, densities, moduli,
//! hinge points) equals that model's own evaluation. The second is what lets one generated
//! function serve every model of its structure.

use flexmb_codegen::traced;
use flexmb_runtime::generated::numbers;
use flexmb_runtime::model::Model;
use flexmb_runtime::zero_order::{Equations0, Layout0, Work0};
use std::path::Path;

fn shipped(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/{name}.toml"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A small deterministic generator (xorshift), so that a failure repeats.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// The generic evaluation `(kin, packed mass, rhs)` of eq. (57) short of its solve, on `free`.
fn generic(model: &Model, x: &[f64], tau: &[f64], free: &[usize]) -> Vec<Vec<f64>> {
    let eqs = Equations0::new(model);
    let n = model.bodies.len();
    let lay = Layout0 { n_bodies: n };
    let mut kin = vec![0.0; lay.n_pos()];
    let mut work = Work0::new(n);
    eqs.system(x, tau, &mut kin, &mut work).unwrap();
    let tri = (0..free.len())
        .flat_map(|i| (0..=i).map(move |j| (i, j)))
        .map(|(i, j)| work.a_dyn[(free[i], free[j])])
        .collect();
    let rhs = free.iter().map(|&i| work.b_dyn[i]).collect();
    vec![kin, tri, rhs]
}

fn assert_close(got: &[Vec<f64>], want: &[Vec<f64>], what: &str) {
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.len(), w.len());
        for (a, b) in g.iter().zip(w) {
            let tol = 1e-12 * b.abs().max(1.0);
            assert!((a - b).abs() <= tol, "{what}: traced {a} vs generic {b}");
        }
    }
}

/// A state of the scene's dimension with the entries the trace holds at zero at zero.
fn state(model: &Model, rng: &mut Rng) -> Vec<f64> {
    let zeroed = flexmb_codegen::scene::zeroed_zero(model);
    let dim = Layout0 {
        n_bodies: model.bodies.len(),
    }
    .dim();
    (0..dim)
        .map(|i| {
            if zeroed.contains(&i) {
                0.0
            } else {
                rng.uniform(-1.0, 1.0)
            }
        })
        .collect()
}

#[test]
fn the_traced_zero_order_is_the_generic_one_on_every_shipped_model() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for name in [
        "three_beam",
        "hub_arm_3d",
        "spin_up",
        "spin_up_linear",
        "stiff_appendage",
        "stiff_beam",
        "high_gain",
    ] {
        let model = Model::from_str(&shipped(name), name).unwrap();
        let t = traced::zero_order(&model);
        for _ in 0..3 {
            let x = state(&model, &mut rng);
            let tau: Vec<f64> = (0..t.sizes[1]).map(|_| rng.uniform(-50.0, 50.0)).collect();
            let got = t.traced.eval(&[&x, &tau, &[], &t.params]);
            assert_close(&got, &generic(&model, &x, &tau, &t.free), name);
        }
    }
}

#[test]
fn one_trace_follows_random_numbers_of_its_structure() {
    let text = shipped("three_beam");
    let model = Model::from_str(&text, "three_beam").unwrap();
    let t = traced::zero_order(&model);
    let structure = numbers::zero_order_structure(&model);
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for trial in 0..20 {
        // Lengths, diameters, densities, moduli and the hinge places within what real beams have.
        let mut edited = text.clone();
        for (from, lo, hi) in [
            ("length = 10.0 ", 2.0, 20.0),
            ("diameter = 0.032 ", 0.01, 0.1),
            ("density = 2700.0 ", 1500.0, 8000.0),
            ("youngs_modulus = 70e9 ", 5e10, 2.1e11),
        ] {
            while edited.contains(from) {
                let to = format!(
                    "{} = {} ",
                    from.split(" =").next().unwrap(),
                    rng.uniform(lo, hi)
                );
                edited = edited.replacen(from, &to, 1);
            }
        }
        let hinge = format!("hinge_xi = {}", rng.uniform(0.2, 0.5));
        edited = edited.replacen("hinge_xi = 0.5", &hinge, 1);
        let other = Model::from_str(&edited, "edited.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            numbers::zero_order_structure(&other),
            structure,
            "trial {trial}"
        );
        let params = numbers::zero_order(&other);
        assert_eq!(params.len(), t.params.len());
        assert_ne!(params, t.params, "trial {trial}: the numbers changed");
        let x = state(&other, &mut rng);
        let tau = [rng.uniform(-100.0, 100.0)];
        let got = t.traced.eval(&[&x, &tau, &[], &params]);
        assert_close(
            &got,
            &generic(&other, &x, &tau, &t.free),
            &format!("trial {trial}"),
        );
    }
}

#[test]
fn a_number_that_becomes_zero_changes_the_structure() {
    let text = shipped("three_beam");
    let model = Model::from_str(&text, "three_beam").unwrap();
    // beam2 hangs at the tip of beam1 (x = 5 m); at beam1's origin its hinge point is zero.
    let shifted = text.replacen("hinge_xi = 0.5", "hinge_xi = 0.0", 1);
    let other = Model::from_str(&shifted, "shifted.toml").unwrap();
    assert_ne!(
        numbers::zero_order_structure(&model),
        numbers::zero_order_structure(&other)
    );
}
