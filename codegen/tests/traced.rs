//! The traced formulation against the runtime's own evaluation of it: the graphs the generator
//! records from `Equations0::system` (the zero order, eq. 57) and from
//! `Nonlinear::system_at_loads` with the sensors (87) and the constraint (59) (the nonlinear
//! family) on the symbolic scalar, evaluated in `f64` at the model's numbers, equal the
//! runtime's `f64` evaluation; and the same graphs at the numbers of another model of the same
//! structure (random lengths, sections, densities, moduli, hinge points) equal that model's own
//! evaluation. The second is what lets one generated function serve every model of its
//! structure.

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
        let other = with_random_numbers(&text, &mut rng, true);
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

/// The generic evaluation of what the nonlinear trace outputs: `Nonlinear::system_at_loads`
/// (kin, row-major a, b), the sensors (87) at `x` and the constraint (59) of `xt` at `x0`.
fn generic_nonlinear(model: &Model, ins: [&[f64]; 7]) -> Vec<Vec<f64>> {
    use flexmb_runtime::first_order::coordinates;
    use flexmb_runtime::first_order::tied::tied_to_free;
    use flexmb_runtime::nonlinear::Nonlinear;
    let [x, tau, force, x0, xt, xi, rate] = ins;
    let n = model.bodies.len();
    let nl = Nonlinear::new(model);
    let np = nl.layout.n_pos();
    let mut kin = vec![0.0; np];
    let (a, b) = nl.system_at_loads(x, tau, force, &mut kin).unwrap();
    let a_rows: Vec<f64> = (0..np)
        .flat_map(|i| (0..np).map(move |j| (i, j)))
        .map(|ij| a[ij])
        .collect();
    vec![
        kin,
        a_rows,
        b.as_slice().to_vec(),
        nl.velocity_sensors(x),
        tied_to_free(&nl, x0, xt),
        coordinates::nonlinear_positions(x0, xi, n).unwrap(),
        coordinates::first_order_rates(x0, rate, n),
    ]
}

/// Inputs of the nonlinear trace: angles away from the 1-2-3 singularity, elastic coordinates
/// small.
fn nonlinear_inputs(sizes: &[usize], rng: &mut Rng) -> [Vec<f64>; 7] {
    let mut draw = |n: usize, a: f64| -> Vec<f64> { (0..n).map(|_| rng.uniform(-a, a)).collect() };
    [
        draw(sizes[0], 0.5),
        draw(sizes[1], 50.0),
        draw(sizes[2], 5.0),
        draw(sizes[4], 0.5),
        draw(sizes[5], 0.05),
        draw(sizes[6], 0.05),
        draw(sizes[7], 0.5),
    ]
}

#[test]
fn the_traced_nonlinear_system_is_the_generic_one_on_every_shipped_model() {
    let mut rng = Rng(0x6a09_e667_f3bc_c908);
    for name in SHIPPED {
        let model = Model::from_str(&shipped(name), name).unwrap();
        let t = traced::nonlinear(&model);
        for _ in 0..3 {
            let [x, tau, force, x0, xt, xi, rate] = nonlinear_inputs(&t.sizes, &mut rng);
            let ins = [&x[..], &tau, &force, &x0, &xt, &xi, &rate];
            let got = t.eval(&t.numbers, ins);
            assert_close(&got, &generic_nonlinear(&model, ins), name);
        }
    }
}

#[test]
fn one_nonlinear_trace_follows_random_numbers_of_its_structure() {
    let text = shipped("three_beam");
    let model = Model::from_str(&text, "three_beam").unwrap();
    let t = traced::nonlinear(&model);
    let structure = numbers::nonlinear_structure(&model);
    let mut rng = Rng(0xbb67_ae85_84ca_a73b);
    for trial in 0..20 {
        let other = with_random_numbers(&text, &mut rng, false);
        assert_eq!(
            numbers::nonlinear_structure(&other),
            structure,
            "trial {trial}: {:?}",
            numbers::nonlinear_difference(&model, &other)
        );
        let params = numbers::nonlinear(&other);
        assert_eq!(params.len(), t.numbers.len());
        assert_ne!(params, t.numbers, "trial {trial}: the numbers changed");
        let [x, tau, force, x0, xt, xi, rate] = nonlinear_inputs(&t.sizes, &mut rng);
        let ins = [&x[..], &tau, &force, &x0, &xt, &xi, &rate];
        let got = t.eval(&params, ins);
        assert_close(
            &got,
            &generic_nonlinear(&other, ins),
            &format!("trial {trial}"),
        );
    }
}

/// The three-beam model `text` with random lengths, diameters, densities and moduli within
/// what real beams have, and with `move_hinge` a random hinge place of beam2 on beam1. (The
/// nonlinear family keeps it: at the shipped place, mid-span, beam1's second function has a
/// node, an exact zero of `Phi_hinge` that the code leaves out, so that another place is
/// another structure; `a_number_that_becomes_zero_changes_the_structure` checks the message.)
fn with_random_numbers(text: &str, rng: &mut Rng, move_hinge: bool) -> Model {
    let mut edited = text.to_string();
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
    if move_hinge {
        let hinge = format!("hinge_xi = {}", rng.uniform(0.2, 0.5));
        edited = edited.replacen("hinge_xi = 0.5", &hinge, 1);
    }
    Model::from_str(&edited, "edited.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The structural zeros of the traced nonlinear mass matrix `sum T^T Mass T` (lower triangle,
/// every velocity) of `text`, the numbers constants (`constants`) or inputs.
fn mass_zeros(text: &str, constants: bool) -> Vec<(usize, usize)> {
    use flexmb_codegen::trace::{Sym, Trace};
    use flexmb_runtime::nonlinear::Nonlinear;
    use flexmb_runtime::scalar::Scalar;
    let model = Model::from_str(text, "mass_zeros.toml").unwrap();
    let nl = Nonlinear::new(&model);
    let (nx, np) = (nl.layout.dim(), nl.layout.n_pos());
    let _trace = Trace::begin();
    let mut k = 0;
    let sym: Nonlinear<Sym> = nl.map_numbers(|v| {
        if constants || v == 0.0 {
            Sym::c(v)
        } else {
            k += 1;
            Sym::input(traced::SLOT_PARAMS, k - 1)
        }
    });
    let inputs =
        |slot: usize, n: usize| -> Vec<Sym> { (0..n).map(|i| Sym::input(slot, i)).collect() };
    let mut kin = vec![Sym::c(0.0); np];
    let (a, _) = sym
        .system_at_loads(
            &inputs(0, nx),
            &inputs(1, nl.torquers.len()),
            &inputs(2, nl.actuators.len()),
            &mut kin,
        )
        .unwrap();
    (0..np)
        .flat_map(|i| (0..=i).map(move |j| (i, j)))
        .filter(|&ij| a[ij].value() == Some(0.0))
        .collect()
}

/// What the numbers as inputs give up, and why it must: three_beam's beam2 and beam3 are equal,
/// so with the numbers constants four entries of the mass matrix cancel to exact zeros; with the
/// numbers as inputs they stay (the code serves models whose beams differ), and a model with
/// beam3 4 % denser has, numbers constants, exactly the zeros the inputs' trace has.
#[test]
fn equal_numbers_cancel_only_as_constants() {
    let text = shipped("three_beam");
    let (constants, inputs) = (mass_zeros(&text, true), mass_zeros(&text, false));
    let lost: Vec<_> = constants.iter().filter(|z| !inputs.contains(z)).collect();
    assert!(inputs.iter().all(|z| constants.contains(z)));
    assert_eq!(lost.len(), 4, "{lost:?}");
    let i = text.rfind("density = 2700.0").unwrap();
    let mut unequal = text.clone();
    unequal.replace_range(i..i + "density = 2700.0".len(), "density = 2800.0");
    assert_eq!(mass_zeros(&unequal, true), inputs);
    println!(
        "three_beam mass matrix: {} structural zeros with the numbers constants, {} with them \
         inputs; lost: {lost:?}",
        constants.len(),
        inputs.len()
    );
}
