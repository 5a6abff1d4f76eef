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

/// The shipped models (`models/*.toml`).
const SHIPPED: [&str; 7] = [
    "three_beam",
    "hub_arm_3d",
    "spin_up",
    "spin_up_linear",
    "stiff_appendage",
    "stiff_beam",
    "high_gain",
];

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
    for name in SHIPPED {
        let model = Model::from_str(&shipped(name), name).unwrap();
        let t = traced::zero_order(&model);
        for _ in 0..3 {
            let x = state(&model, &mut rng);
            let tau: Vec<f64> = (0..t.sizes[1]).map(|_| rng.uniform(-50.0, 50.0)).collect();
            let got = t.eval(&x, &tau, &t.numbers);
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
        assert_eq!(params.len(), t.numbers.len());
        assert_ne!(params, t.numbers, "trial {trial}: the numbers changed");
        let x = state(&other, &mut rng);
        let tau = [rng.uniform(-100.0, 100.0)];
        let got = t.eval(&x, &tau, &params);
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

#[test]
fn the_split_at_the_numbers_moves_work_out_of_the_right_hand_side() {
    // `main` after `prepare` is the whole trace (the first test), and `main` reads no
    // operation of the numbers alone: each of its inputs `params` is read by an operation
    // that also reads the state or the torques, or is an output.
    let model = Model::from_str(&shipped("three_beam"), "three_beam").unwrap();
    let t = traced::zero_order(&model);
    let whole = t.main.operations() + t.prepare.operations();
    assert!(
        t.prepare.operations() > 0,
        "nothing of the numbers alone to hoist"
    );
    assert!(whole > t.main.operations());
    assert_eq!(t.sizes[3], t.params.len());
    println!(
        "three_beam zero order traced: {} operations per right-hand side, {} once per model",
        t.main.operations(),
        t.prepare.operations()
    );
}

#[test]
fn the_traced_nonlinear_system_is_the_generic_one_on_every_shipped_model() {
    use flexmb_runtime::nonlinear::Nonlinear;
    let mut rng = Rng(0x6a09_e667_f3bc_c908);
    for name in SHIPPED {
        let model = Model::from_str(&shipped(name), name).unwrap();
        let t = traced::nonlinear(&model);
        let nl = Nonlinear::new(&model);
        let np = nl.layout.n_pos();
        for _ in 0..3 {
            // Angles away from the 1-2-3 singularity, elastic coordinates small.
            let x: Vec<f64> = (0..t.sizes[0]).map(|_| rng.uniform(-0.5, 0.5)).collect();
            let tau: Vec<f64> = (0..t.sizes[1]).map(|_| rng.uniform(-50.0, 50.0)).collect();
            let force: Vec<f64> = (0..t.sizes[2]).map(|_| rng.uniform(-5.0, 5.0)).collect();
            let got = t.traced.eval(&[&x, &tau, &force]);
            let mut kin = vec![0.0; np];
            let (a, b) = nl.system_at_loads(&x, &tau, &force, &mut kin).unwrap();
            let a_rows: Vec<f64> = (0..np)
                .flat_map(|i| (0..np).map(move |j| (i, j)))
                .map(|ij| a[ij])
                .collect();
            assert_close(&got, &[kin, a_rows, b.as_slice().to_vec()], name);
        }
    }
}
