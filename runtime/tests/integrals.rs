//! Beam functions (eq. 88) and substructure integrals (eqs. 5a, 14, 16, 83-86) against the
//! literature, closed forms derived by hand, and direct quadrature with a different rule.

// Reference values are quoted with the digits mpmath printed; one of them happens to be -sqrt(2).
// Index loops over parallel arrays read closer to the formulas than zipped iterators.
#![allow(
    clippy::excessive_precision,
    clippy::approx_constant,
    clippy::needless_range_loop
)]

use flexmb_runtime::integrals::{skew, Integrals};
use flexmb_runtime::model::{
    Beam, BendDir, Body, BodyKind, Family, Halves, InitialState, Rigid, ShapeCombo, ShapeSet,
    ShapeTerm,
};
use flexmb_runtime::quadrature::Composite;
use flexmb_runtime::shape::{eigenvalue, one_minus_sigma_of, sigma, BeamBasis, BeamFunction};
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::f64::consts::PI;

use Family::{ClampedFree as CF, ClampedPinned as CP};

/// Values quoted in the brief (15 digits).
const CF_LITERATURE: [f64; 5] = [
    1.87510406871196,
    4.69409113297418,
    7.85475743823761,
    10.9955407348755,
    14.1371683910465,
];
/// Values quoted in the brief. NOTE: CP3 and CP4 are wrong past the 10th and 12th digit
/// (see [`CP_MPMATH`]); CP1, CP2, CP5 agree to all 15 digits.
const CP_LITERATURE: [f64; 5] = [
    3.92660231204792,
    7.06858274562873,
    10.2101761241668,
    13.3517687777666,
    16.4933614313464,
];
/// Roots to 20 digits from mpmath `findroot` at 60 digits (`cos l cosh l + 1`, `tan l - tanh l`).
const CF_MPMATH: [f64; 5] = [
    1.8751040687119611664,
    4.6940911329741745764,
    7.8547574382376125649,
    10.995540734875466991,
    14.137168391046470581,
];
const CP_MPMATH: [f64; 5] = [
    3.9266023120479187782,
    7.0685827456287320886,
    10.210176122813030545,
    13.351768777754093124,
    16.493361431346409781,
];

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Max |a - b| / max |b| over all entries.
fn rel_mat(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    let scale = b.amax().max(f64::MIN_POSITIVE);
    (a - b).amax() / scale
}

fn combo(family: Family, index: usize) -> ShapeCombo {
    let tag = match family {
        CF => "CF",
        CP => "CP",
    };
    ShapeCombo {
        label: format!("{tag}{index}"),
        terms: vec![ShapeTerm {
            coef: 1.0,
            family,
            index,
        }],
    }
}

/// The paper's beam data (Sec. VIII): l = 10 m, d = 0.032 m, aluminium.
fn beam(xi: [f64; 2], halves: Halves, bending: Vec<BendDir>, functions: Vec<ShapeCombo>) -> Beam {
    let d: f64 = 0.032;
    let area = PI * d * d / 4.0;
    let i = PI * d.powi(4) / 64.0;
    Beam {
        length: 10.0,
        diameter: Some(d),
        area,
        iy: i,
        iz: i,
        density: 2700.0,
        youngs_modulus: 70e9,
        xi,
        bending,
        shapes: ShapeSet { halves, functions },
        damping_ratio: Vec::new(),
        table: None,
    }
}

fn cantilever(functions: Vec<ShapeCombo>) -> Beam {
    beam([0.0, 1.0], Halves::OneSided, vec![BendDir::Y], functions)
}

/// A rule unlike the one the code uses (31 points, 97 panels), for independent integrals on [0, 1].
fn reference_rule(a: f64, b: f64, breaks: &[f64]) -> Composite {
    Composite::new(a, b, breaks, 31, 97)
}

/// Lowest `w` of `K v = w^2 M v`: Cholesky `M = L L^T`, symmetric eigenvalues of
/// `L^-1 K L^-T`.
fn first_frequency(k: &DMatrix<f64>, m: &DMatrix<f64>) -> f64 {
    let l = m
        .clone()
        .cholesky()
        .expect("mass matrix is positive definite")
        .l();
    let x = l.solve_lower_triangular(k).expect("L is invertible");
    let a = l
        .solve_lower_triangular(&x.transpose())
        .expect("L is invertible");
    let a = (&a + a.transpose()) * 0.5;
    a.symmetric_eigenvalues().min().sqrt()
}

#[test]
fn eigenvalues_match_the_literature() {
    for i in 1..=5 {
        let (cf, cp) = (eigenvalue(CF, i), eigenvalue(CP, i));
        assert!(rel(cf, CF_MPMATH[i - 1]) < 2e-16, "CF{i}: {cf}");
        assert!(rel(cp, CP_MPMATH[i - 1]) < 2e-16, "CP{i}: {cp}");
        assert!(rel(cf, CF_LITERATURE[i - 1]) < 1e-13, "CF{i}: {cf}");
        // The brief's CP3 (10.2101761241668) and CP4 (13.3517687777666) are off by 1.3e-10 and
        // 9e-13 relative; the 20-digit roots above settle it.
        let tol = if i == 3 { 2e-10 } else { 1e-12 };
        assert!(rel(cp, CP_LITERATURE[i - 1]) < tol, "CP{i}: {cp}");
    }
    // 60-digit values (mpmath findroot on cos l cosh l + 1 and tan l - tanh l).
    assert!(rel(eigenvalue(CF, 20), 61.26105674500096815) < 1e-15);
    assert!(rel(eigenvalue(CP, 20), 63.617251235193313079) < 1e-15);
    // Far out the roots approach (2i-1) pi/2 and (4i+1) pi/4.
    assert!(rel(eigenvalue(CF, 50), 99.0 * PI / 2.0) < 1e-15);
    assert!(rel(eigenvalue(CP, 50), 201.0 * PI / 4.0) < 1e-15);
}

#[test]
fn sigma_matches_the_textbook_form_and_cancellation_free_complement() {
    // The paper's rounded values.
    let paper = [0.734, 1.018, 0.999, 1.000, 1.000];
    for i in 1..=5 {
        assert!(
            (sigma(CF, i) - paper[i - 1]).abs() < 6e-4,
            "CF{i}: {}",
            sigma(CF, i)
        );
        // Where it does not cancel badly, the textbook form agrees.
        for fam in [CF, CP] {
            let l = eigenvalue(fam, i);
            let textbook = match fam {
                CF => (l.cosh() + l.cos()) / (l.sinh() + l.sin()),
                CP => (l.cosh() - l.cos()) / (l.sinh() - l.sin()),
            };
            assert!(rel(sigma(fam, i), textbook) < 1e-14, "{fam:?}{i}");
        }
    }
    // 1 - sigma at the 20th function, textbook form in 150-digit arithmetic (60 digits are not
    // enough for CP20: the textbook numerator cancels 82 digits).
    assert!(rel(one_minus_sigma_of(CF, 20), -4.962392316828421230155916e-27) < 1e-13);
    assert!(rel(one_minus_sigma_of(CP, 20), -1.106082866554946435143946e-55) < 1e-13);
}

#[test]
fn twentieth_functions_match_high_precision_values() {
    // (z, psi, psi', psi'') from mpmath at 60 digits with the textbook form of (88).
    let cf20 = [
        (
            0.5,
            -1.4142135623730950488,
            -6.1030233247630983265e-12,
            5307.4262238253678857,
        ),
        (
            0.95,
            1.028631656473362781,
            53.40208804582907535,
            -4211.2278192216036075,
        ),
        (1.0, -2.0, -122.5221134900019363, 0.0),
    ];
    let cp20 = [
        (
            0.5,
            -0.5411961001461816492,
            83.119944391138526415,
            2190.3043158239772654,
        ),
        (
            0.95,
            0.055521763902743794242,
            -89.899017137633298733,
            -224.70516521734909144,
        ),
        (1.0, 0.0, 89.968379497706916502, 0.0),
    ];
    for (fam, table) in [(CF, cf20), (CP, cp20)] {
        let f = BeamFunction::new(fam, 20);
        let l = f.lambda;
        for (z, p, d, dd) in table {
            let v = f.eval(z);
            // Absolute errors on the scale lambda^k of each derivative.
            assert!((v[0] - p).abs() < 1e-13, "{fam:?}20 psi({z}) = {}", v[0]);
            assert!(
                (v[1] - d).abs() / l < 1e-13,
                "{fam:?}20 psi'({z}) = {}",
                v[1]
            );
            assert!(
                (v[2] - dd).abs() / (l * l) < 1e-13,
                "{fam:?}20 psi''({z}) = {}",
                v[2]
            );
        }
    }
}

#[test]
fn beam_functions_are_orthonormal_up_to_the_twentieth() {
    let rule = reference_rule(0.0, 1.0, &[]);
    let n = 20;
    for fam in [CF, CP] {
        let fs: Vec<BeamFunction> = (1..=n).map(|i| BeamFunction::new(fam, i)).collect();
        let mut mass = DMatrix::<f64>::zeros(n, n);
        let mut stiff = DMatrix::<f64>::zeros(n, n);
        rule.for_each(|z, w| {
            let v: Vec<[f64; 3]> = fs.iter().map(|f| f.eval(z)).collect();
            for i in 0..n {
                for j in 0..n {
                    mass[(i, j)] += w * v[i][0] * v[j][0];
                    stiff[(i, j)] += w * v[i][2] * v[j][2];
                }
            }
        });
        let (mut worst_m, mut worst_k, mut worst_o) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..n {
            let l4 = fs[i].lambda.powi(4);
            worst_m = worst_m.max((mass[(i, i)] - 1.0).abs());
            worst_k = worst_k.max(rel(stiff[(i, i)], l4));
            for j in 0..n {
                if i != j {
                    worst_o = worst_o.max(mass[(i, j)].abs());
                    let scale = (fs[i].lambda * fs[j].lambda).powi(2);
                    worst_o = worst_o.max(stiff[(i, j)].abs() / scale);
                }
            }
        }
        println!("{fam:?}1..{n}: |int psi^2 - 1| <= {worst_m:.1e}, int psi''^2 rel err <= {worst_k:.1e}, orthogonality <= {worst_o:.1e}");
        assert!(worst_m < 1e-12 && worst_k < 1e-12 && worst_o < 1e-12);
    }
}

#[test]
fn beam_functions_meet_their_boundary_conditions() {
    for i in 1..=25 {
        for fam in [CF, CP] {
            let f = BeamFunction::new(fam, i);
            let l = f.lambda;
            let (v0, v1) = (f.eval(0.0), f.eval(1.0));
            assert!(
                v0[0].abs() < 1e-14 && v0[1].abs() / l < 1e-14,
                "{fam:?}{i} clamped at 0"
            );
            assert!(
                (v0[2] / (l * l) - 2.0).abs() < 1e-14,
                "psi''(0) = 2 lambda^2"
            );
            assert!(
                v1[2].abs() / (l * l) < 1e-12,
                "{fam:?}{i}: no moment at z = 1"
            );
            match fam {
                // The free tip of a normalized cantilever mode moves by 2 (-1)^(i+1).
                CF => assert!((v1[0] - 2.0 * if i % 2 == 1 { 1.0 } else { -1.0 }).abs() < 1e-12),
                CP => assert!(v1[0].abs() < 1e-12, "CP{i} pinned at 1: {}", v1[0]),
            }
        }
    }
}

#[test]
fn uniform_cantilever_mass_stiffness_and_first_frequency() {
    let b = cantilever(vec![combo(CF, 1), combo(CF, 2), combo(CF, 3)]);
    let int = Integrals::of_beam(&b);
    let m = b.mass();
    let ei = b.youngs_modulus * b.iz;
    let l3 = b.length.powi(3);
    let m_expect = DMatrix::identity(3, 3) * m;
    let k_expect = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(3, |i, _| {
        ei / l3 * CF_MPMATH[i].powi(4)
    }));
    let (em, ek) = (rel_mat(&int.m_q, &m_expect), rel_mat(&int.k_q, &k_expect));
    println!("CF1..3 cantilever: m_q rel err {em:.1e}, k_q rel err {ek:.1e}");
    assert!(em < 1e-13 && ek < 1e-12);

    let exact = CF_MPMATH[0].powi(2) * (ei / (b.density * b.area * b.length.powi(4))).sqrt();
    let w1 = first_frequency(&int.k_q, &int.m_q);
    println!(
        "CF1..3: w1 = {w1} rad/s, exact {exact}, rel err {:.1e}",
        rel(w1, exact)
    );
    assert!(rel(w1, exact) < 1e-13);
}

/// Clamped-pinned functions all vanish at z = 1, so no combination of them moves a cantilever's
/// tip: the Ritz frequency is stuck at the clamped-pinned value, not the clamped-free one.
#[test]
fn clamped_pinned_functions_alone_cannot_move_the_tip() {
    let b = cantilever((1..=8).map(|i| combo(CP, i)).collect());
    let int = Integrals::of_beam(&b);
    let scale = (b.youngs_modulus * b.iz / (b.density * b.area * b.length.powi(4))).sqrt();
    let w1 = first_frequency(&int.k_q, &int.m_q);
    assert!(rel(w1, CP_MPMATH[0].powi(2) * scale) < 1e-12, "w1 = {w1}");
}

/// A Rayleigh-Ritz basis that is admissible but not the cantilever's modes: CF2 (to free the tip)
/// plus CP1..CPn. Its first frequency must decrease monotonically towards the exact value.
#[test]
fn rayleigh_ritz_converges_from_above_to_the_cantilever_frequency() {
    let scale = {
        let b = cantilever(vec![]);
        (b.youngs_modulus * b.iz / (b.density * b.area * b.length.powi(4))).sqrt()
    };
    let exact = CF_MPMATH[0].powi(2) * scale;
    let mut previous = f64::INFINITY;
    for n in 1..=8 {
        let mut fs = vec![combo(CF, 2)];
        fs.extend((1..=n).map(|i| combo(CP, i)));
        let int = Integrals::of_beam(&cantilever(fs));
        let w1 = first_frequency(&int.k_q, &int.m_q);
        println!(
            "CF2 + CP1..CP{n}: w1 = {w1:.12} rad/s, rel err {:.3e}",
            (w1 - exact) / exact
        );
        assert!(
            w1 >= exact * (1.0 - 1e-13),
            "Ritz frequency below the exact one"
        );
        assert!(
            w1 <= previous * (1.0 + 1e-13),
            "Ritz frequency went up when adding CP{n}"
        );
        previous = w1;
    }
    assert!(rel(previous, exact) < 1e-3);
}

#[test]
fn uniform_rod_closed_forms() {
    let fs = || {
        vec![
            combo(CF, 1),
            combo(CP, 1),
            combo(CF, 2),
            combo(CP, 2),
            combo(CF, 3),
            combo(CP, 3),
        ]
    };
    let cases = [
        ([0.0, 1.0], Halves::OneSided),
        ([-1.0, 0.0], Halves::OneSided),
        ([-0.5, 0.5], Halves::Antisymmetric),
        ([-0.3, 0.7], Halves::Symmetric),
    ];
    for (xi, halves) in cases {
        let b = beam(xi, halves, vec![BendDir::Y, BendDir::Z], fs());
        let int = Integrals::of_beam(&b);
        let (m, l, d) = (b.mass(), b.length, 0.032);
        let [xl, xr] = xi;
        assert!(rel(int.mass, m) < 1e-14);
        let s0 = Vector3::new(m * l * (xl + xr) / 2.0, 0.0, 0.0);
        assert!(
            (int.s0 - s0).norm() < 1e-13 * m * l,
            "{xi:?}: s0 = {}",
            int.s0
        );
        let jt = m * l * l * (xr.powi(3) - xl.powi(3)) / 3.0;
        let j0 = Matrix3::from_diagonal(&Vector3::new(
            m * d * d / 8.0,
            m * d * d / 16.0 + jt,
            m * d * d / 16.0 + jt,
        ));
        assert!(
            (int.j0 - j0).norm() < 1e-13 * j0.norm(),
            "{xi:?}: j0 = {}",
            int.j0
        );
    }

    // Phi-bar and Phi-tilde of a cantilever from closed forms derived with psi'''' = lambda^4 psi:
    // int psi = (psi'''(1) - psi'''(0)) / lambda^4 and int z psi = (psi'''(1) - psi''(1) +
    // psi''(0)) / lambda^4, with psi''(0) = 2 lambda^2, psi'''(0) = -2 sigma lambda^3; the free end
    // has psi'' = psi''' = 0 and the pinned end psi'' = 0,
    // psi'''(1) = -2 lambda^3 sin l / (1 - sin l / sinh l).
    //   CF: int psi = 2 sigma / lambda,  int z psi = 2 / lambda^2;
    //   CP: int psi = 2 (sigma - sin l / (1 - sin l / sinh l)) / lambda,
    //       int z psi = 2 / lambda^2 - 2 sin l / (1 - sin l / sinh l) / lambda.
    let b = beam(
        [0.0, 1.0],
        Halves::OneSided,
        vec![BendDir::Y, BendDir::Z],
        fs(),
    );
    let int = Integrals::of_beam(&b);
    let (m, l) = (b.mass(), b.length);
    let n_f = 6;
    for (k, f) in b.shapes.functions.iter().enumerate() {
        let t = f.terms[0];
        let (lam, sig) = (eigenvalue(t.family, t.index), sigma(t.family, t.index));
        let (int_psi, int_z_psi) = match t.family {
            CF => (2.0 * sig / lam, 2.0 / (lam * lam)),
            CP => {
                let tip = lam.sin() / (1.0 - lam.sin() / lam.sinh());
                (2.0 * (sig - tip) / lam, 2.0 / (lam * lam) - 2.0 * tip / lam)
            }
        };
        // Y bending: u = (0, phi, 0); r~ u = l xi phi e_z.
        assert!(rel(int.phi_bar[(1, k)], m * int_psi) < 1e-13, "{}", f.label);
        assert!(
            rel(int.phi_tilde[(2, k)], m * l * int_z_psi) < 1e-13,
            "{}",
            f.label
        );
        // Z bending: u = (0, 0, phi); r~ u = -l xi phi e_y.
        assert!(
            rel(int.phi_bar[(2, n_f + k)], m * int_psi) < 1e-13,
            "{}",
            f.label
        );
        assert!(
            rel(int.phi_tilde[(1, n_f + k)], -m * l * int_z_psi) < 1e-13,
            "{}",
            f.label
        );
        assert_eq!(int.phi_bar[(0, k)], 0.0);
        assert_eq!(int.phi_tilde[(0, k)], 0.0);
    }
    // The paper's literature check: int_0^1 z CF1 dz = 2 / lambda_1^2 = 0.5688257437099107 (mpmath).
    assert!(rel(int.phi_tilde[(2, 0)] / (m * l), 0.56882574370991074181) < 1e-14);
}

#[test]
fn antisymmetric_centre_beam() {
    let fs = vec![combo(CF, 1), combo(CP, 1), combo(CF, 2), combo(CP, 2)];
    let b = beam([-0.5, 0.5], Halves::Antisymmetric, vec![BendDir::Y], fs);
    let basis = BeamBasis::new(&b);
    assert_eq!(basis.breakpoints(), vec![0.0]);
    let psis: Vec<BeamFunction> = b
        .shapes
        .functions
        .iter()
        .map(|f| BeamFunction::new(f.terms[0].family, f.terms[0].index))
        .collect();
    for k in 0..41 {
        let xi = 0.5 * k as f64 / 40.0;
        let (p, n) = (basis.eval(xi), basis.eval(-xi));
        for j in 0..4 {
            let v = psis[j].eval(2.0 * xi);
            assert!((p.phi[j] - v[0]).abs() < 1e-14, "phi(xi) = psi(2 xi)");
            assert!((p.d1[j] - 2.0 * v[1]).abs() < 1e-13);
            assert!((p.d2[j] - 4.0 * v[2]).abs() < 1e-12);
            assert!((n.phi[j] + p.phi[j]).abs() < 1e-14, "odd");
            assert!((n.d1[j] - p.d1[j]).abs() < 1e-13, "even slope");
            // The curvature jumps at xi = 0 (eval(0) takes the right-hand limit).
            if k > 0 {
                assert!((n.d2[j] + p.d2[j]).abs() < 1e-12, "odd curvature");
            }
        }
    }
    let z = basis.eval(0.0);
    assert!(
        z.phi.iter().chain(&z.d1).all(|v| v.abs() < 1e-14),
        "clamped at the middle"
    );

    let int = Integrals::of_beam(&b);
    let m = b.mass();
    assert!(int.phi_bar.amax() < 1e-14 * m, "phi_bar = {}", int.phi_bar);
    assert!(int.s0.norm() < 1e-14 * m * b.length);
    // Each half carries psi(2 xi) over half the length: M_kk = m int_0^1 psi^2 dz = m, and
    // K_kk = 16 E I lambda^4 / l^3 (two halves, each (2^2)^2 / 2).
    let ei = b.youngs_modulus * b.iz;
    for (k, lam) in [
        CF_LITERATURE[0],
        CP_LITERATURE[0],
        CF_LITERATURE[1],
        CP_LITERATURE[1],
    ]
    .into_iter()
    .enumerate()
    {
        assert!(rel(int.m_q[(k, k)], m) < 1e-13);
        assert!(rel(int.k_q[(k, k)], 16.0 * ei * lam.powi(4) / b.length.powi(3)) < 1e-12);
    }
    // Same-family functions stay orthogonal; CF and CP ones do not.
    assert!(int.m_q[(0, 2)].abs() < 1e-13 * m && int.m_q[(1, 3)].abs() < 1e-13 * m);
    assert!(int.m_q[(0, 1)].abs() > 0.1 * m);
}

#[test]
fn psi_is_the_rotation_of_phi() {
    let fs = vec![combo(CF, 1), combo(CP, 2), combo(CF, 4)];
    let b = beam(
        [-0.3, 0.7],
        Halves::Antisymmetric,
        vec![BendDir::Z, BendDir::Y],
        fs,
    );
    let basis = BeamBasis::new(&b);
    let h = 1e-6;
    for xi in [-0.29, -0.1, 0.05, 0.3, 0.69] {
        let psi = basis.psi(xi);
        let dphi = (basis.phi(xi + h) - basis.phi(xi - h)) / (2.0 * h * b.length);
        // Z bending (columns 0..3) rotates about y by -du_z/dx; Y bending about z by +du_y/dx.
        let mut expect = DMatrix::zeros(3, 6);
        for c in 0..6 {
            expect[(1, c)] = -dphi[(2, c)];
            expect[(2, c)] = dphi[(1, c)];
        }
        assert!(
            rel_mat(&psi, &expect) < 1e-8,
            "xi = {xi}: {psi} vs {expect}"
        );
        assert!(psi.row(0).amax() == 0.0);
    }
}

#[test]
fn omega_matrices_against_direct_quadrature() {
    let fs = vec![
        combo(CF, 1),
        combo(CP, 1),
        ShapeCombo {
            label: "CF2 + 0.5*CP2".into(),
            terms: vec![
                ShapeTerm {
                    coef: 1.0,
                    family: CF,
                    index: 2,
                },
                ShapeTerm {
                    coef: 0.5,
                    family: CP,
                    index: 2,
                },
            ],
        },
    ];
    let mut b = beam(
        [-0.3, 0.7],
        Halves::Symmetric,
        vec![BendDir::Y, BendDir::Z],
        fs,
    );
    b.iy *= 2.0; // distinct stiffness in the two planes
    let int = Integrals::of_beam(&b);
    let basis = BeamBasis::new(&b);
    let n_q = 6;
    let rho_a_l = b.density * b.area * b.length;
    let omega = Vector3::new(0.3, -1.1, 0.7);
    let w = omega.z;
    let (om, om_z) = (skew(&omega), skew(&Vector3::new(0.0, 0.0, w)));

    let mut h_bar = DMatrix::zeros(n_q, n_q);
    let mut h_bar_z = DMatrix::zeros(n_q, n_q);
    let mut h_tilde = DMatrix::zeros(n_q, n_q);
    let mut phi_hat = DMatrix::zeros(3, n_q);
    let mut k_q = DMatrix::zeros(n_q, n_q);
    reference_rule(-0.3, 0.7, &[0.0]).for_each(|xi, wt| {
        let phi = basis.phi(xi);
        let r = skew(&Vector3::new(b.length * xi, 0.0, 0.0));
        let dw = wt * rho_a_l;
        h_bar += phi.transpose() * (om * om) * &phi * dw;
        h_bar_z += phi.transpose() * (om_z * om_z) * &phi * dw;
        h_tilde += phi.transpose() * om * &phi * dw;
        phi_hat += (r * om) * &phi * dw;
        let v = basis.eval(xi);
        for d in 0..2 {
            let ei = b.youngs_modulus * if d == 0 { b.iz } else { b.iy };
            for i in 0..3 {
                for j in 0..3 {
                    k_q[(3 * d + i, 3 * d + j)] += wt * ei / b.length.powi(3) * v.d2[i] * v.d2[j];
                }
            }
        }
    });

    let errs = [
        rel_mat(&int.h_bar(&omega), &h_bar),
        rel_mat(&int.h_tilde(&omega), &h_tilde),
        rel_mat(&int.phi_hat(&omega), &phi_hat),
        rel_mat(&int.k_q, &k_q),
        rel_mat(&int.h_bar(&Vector3::new(0.0, 0.0, w)), &h_bar_z),
    ];
    println!(
        "H-bar, H-tilde, Phi-hat, K, H-bar(w e_z) vs direct quadrature: {}",
        errs.map(|e| format!("{e:.1e}")).join(", ")
    );
    assert!(errs.iter().all(|e| *e < 1e-13));

    let hz = int.h_bar(&Vector3::new(0.0, 0.0, w));
    let expect = -(&int.n[0][0] + &int.n[1][1]) * (w * w);
    assert!(rel_mat(&hz, &expect) < 1e-14);
    let ht = int.h_tilde(&omega);
    assert!(
        (&ht + ht.transpose()).amax() < 1e-14 * ht.amax(),
        "H-tilde skew"
    );
    let hb = int.h_bar(&omega);
    assert!(
        (&hb - hb.transpose()).amax() < 1e-14 * hb.amax(),
        "H-bar symmetric"
    );
    assert!(
        (&int.m_q - int.m_q.transpose()).amax() == 0.0
            || rel_mat(&int.m_q, &int.m_q.transpose()) < 1e-15
    );
    for a in 0..3 {
        for c in 0..3 {
            assert!(
                rel_mat(&int.n[a][c], &int.n[c][a].transpose()) < 1e-15
                    || int.n[a][c].amax() == 0.0
            );
        }
    }
}

#[test]
fn twentieth_functions_in_a_beam_stay_orthonormal() {
    let b = cantilever(
        (18..=20)
            .flat_map(|i| [combo(CF, i), combo(CP, i)])
            .collect(),
    );
    let int = Integrals::of_beam(&b);
    let m = b.mass();
    for i in 0..6 {
        assert!(rel(int.m_q[(i, i)], m) < 1e-12);
        let fam = if i % 2 == 0 { CF } else { CP };
        let lam = eigenvalue(fam, 18 + i / 2);
        let k = b.youngs_modulus * b.iz / b.length.powi(3) * lam.powi(4);
        assert!(rel(int.k_q[(i, i)], k) < 1e-12);
        for j in 0..6 {
            if i != j && i % 2 == j % 2 {
                assert!(int.m_q[(i, j)].abs() < 1e-12 * m);
            }
        }
    }
}

#[test]
fn rigid_body_parallel_axes() {
    let rigid = Rigid {
        mass: 2.0,
        center_of_mass: Vector3::new(0.1, -0.2, 0.3),
        inertia: Matrix3::new(1.0, 0.1, 0.0, 0.1, 2.0, 0.2, 0.0, 0.2, 3.0),
    };
    let body = Body {
        name: "hub".into(),
        parent: None,
        hinge: Vector3::zeros(),
        hinge_xi: None,
        kind: BodyKind::Rigid(rigid),
        initial: InitialState {
            theta: Vector3::zeros(),
            omega: Vector3::zeros(),
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            q: vec![],
            p: vec![],
        },
        fixed: false,
        declared_at: 0,
    };
    let int = Integrals::of_body(&body);
    // By hand: m (|c|^2 I - c c^T) with |c|^2 = 0.14.
    let j0 = Matrix3::new(1.26, 0.14, -0.06, 0.14, 2.2, 0.32, -0.06, 0.32, 3.1);
    assert!((int.j0 - j0).norm() < 1e-14, "{}", int.j0);
    assert!((int.s0 - Vector3::new(0.2, -0.4, 0.6)).norm() < 1e-15);
    assert_eq!(int.mass, 2.0);
    assert_eq!(int.n_q, 0);
    assert_eq!(int.phi_bar.shape(), (3, 0));
    assert_eq!(int.phi_hat(&Vector3::<f64>::x()).shape(), (3, 0));
    assert_eq!(int.m_q.shape(), (0, 0));
    assert_eq!(int.h_bar(&Vector3::<f64>::z()).shape(), (0, 0));
    assert_eq!(int.phi_at(0.3).shape(), (3, 0));
}

#[test]
fn skew_is_the_cross_product() {
    let (a, b) = (Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, 0.7, -1.1));
    assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
}

/// Point values (hinges, actuators, tips) carry exact zeros where the closed forms have them,
/// not round-off (they would enter the generated code as live terms), and only there:
/// a cantilever of CF1..CF3 and CP1, CP2 is clamped at 0 (`Phi`, `Psi` vanish), the CP functions
/// are pinned at the tip (value 0, slope not), and an interior point has no zero.
#[test]
fn point_values_are_exact_zeros_where_the_closed_forms_vanish() {
    let b = cantilever(vec![
        combo(CF, 1),
        combo(CF, 2),
        combo(CF, 3),
        combo(CP, 1),
        combo(CP, 2),
    ]);
    let basis = BeamBasis::new(&b);
    assert_eq!(basis.phi(0.0), DMatrix::zeros(3, 5));
    assert_eq!(basis.psi(0.0), DMatrix::zeros(3, 5));
    let (tip, tip_slope) = (basis.phi(1.0), basis.psi(1.0));
    for k in 0..5 {
        let cf = k < 3;
        assert_eq!(tip[(1, k)] == 0.0, !cf, "phi_{k}(1) = {}", tip[(1, k)]);
        if cf {
            assert!((tip[(1, k)].abs() - 2.0).abs() < 1e-12);
        }
        assert!(tip_slope[(2, k)] != 0.0, "a slope at the tip");
    }
    let inner = basis.phi(0.37);
    assert!((0..5).all(|k| inner[(1, k)] != 0.0));
    // The antisymmetric centre beam of the three-beam example: odd about its middle.
    let centre = beam(
        [-0.5, 0.5],
        Halves::Antisymmetric,
        vec![BendDir::Y],
        vec![combo(CF, 1), combo(CP, 1), combo(CF, 2), combo(CP, 2)],
    );
    assert_eq!(BeamBasis::new(&centre).phi(0.0), DMatrix::zeros(3, 4));
}

// ---------------------------------------------------------------------------------------------
// Non-uniform beams (`section_table`)

use flexmb_runtime::model::{Model, SectionTable};

/// A beam of the paper's section given as a `section_table` of `rows` rows (constant values).
fn tabulated(b: &Beam, rows: usize) -> Beam {
    let (rho_a, ei_y, ei_z) = (
        b.density * b.area,
        b.youngs_modulus * b.iy,
        b.youngs_modulus * b.iz,
    );
    let xi: Vec<f64> = (0..rows)
        .map(|k| b.xi[0] + (b.xi[1] - b.xi[0]) * k as f64 / (rows - 1) as f64)
        .collect();
    let mut t = b.clone();
    t.table = Some(SectionTable {
        rho_a: vec![rho_a; rows],
        ei_y: vec![ei_y; rows],
        ei_z: vec![ei_z; rows],
        rho_iy: vec![b.density * b.iy; rows],
        rho_iz: vec![b.density * b.iz; rows],
        xi,
    });
    (t.diameter, t.area, t.density, t.youngs_modulus) = (None, 1.0, rho_a, 1.0);
    (t.iy, t.iz) = (ei_y, ei_z);
    t
}

#[test]
fn a_constant_section_table_is_the_uniform_beam() {
    // Every integral, the sections' rotary inertia included.
    let funcs = vec![combo(CF, 1), combo(CP, 1), combo(CF, 2), combo(CP, 2)];
    let uniform = beam(
        [-0.3, 0.7],
        Halves::Antisymmetric,
        vec![BendDir::Y, BendDir::Z],
        funcs,
    );
    let a = Integrals::of_beam(&uniform);
    let b = Integrals::of_beam(&tabulated(&uniform, 4));
    let pairs = [
        ("M", &a.m_q, &b.m_q),
        ("K", &a.k_q, &b.k_q),
        ("k_g", &a.k_g, &b.k_g),
        ("phi_bar", &a.phi_bar, &b.phi_bar),
        ("phi_tilde", &a.phi_tilde, &b.phi_tilde),
        ("N_yy", &a.n[1][1], &b.n[1][1]),
        ("H_tilde_x", &a.h_tilde[0], &b.h_tilde[0]),
    ];
    for (what, x, y) in pairs {
        let e = rel_mat(y, x);
        assert!(e < 1e-13, "{what}: {e:.2e}");
    }
    assert!(rel(b.mass, a.mass) < 1e-14);
    assert!((b.s0 - a.s0).norm() < 1e-13 * a.mass);
    assert!((a.j0 - b.j0).norm() < 1e-12 * a.j0.norm());
}

/// The natural frequencies (rad/s) of a cantilever with `rho A` and `E I` linear in `x` from
/// `(m0, ei0)` at the clamp to `(m1, ei1)` at the tip, by an independent finite-element model:
/// `n` Hermite-cubic Euler-Bernoulli elements, each with its section's linear variation
/// integrated exactly (5-point Gauss-Legendre), consistent mass.
fn tapered_fe_frequencies(l: f64, m0: f64, m1: f64, ei0: f64, ei1: f64, n: usize) -> Vec<f64> {
    let h = l / n as f64;
    let dofs = 2 * n; // w and w' at nodes 1..=n (node 0 clamped)
    let mut k = DMatrix::<f64>::zeros(dofs, dofs);
    let mut m = DMatrix::<f64>::zeros(dofs, dofs);
    let gauss = [
        (-0.906_179_845_938_664, 0.236_926_885_056_189),
        (-0.538_469_310_105_683, 0.478_628_670_499_366),
        (0.0, 0.568_888_888_888_889),
        (0.538_469_310_105_683, 0.478_628_670_499_366),
        (0.906_179_845_938_664, 0.236_926_885_056_189),
    ];
    for e in 0..n {
        let mut ke = [[0.0; 4]; 4];
        let mut me = [[0.0; 4]; 4];
        for (g, w) in gauss {
            let s = 0.5 * (g + 1.0); // in [0, 1] along the element
            let x = (e as f64 + s) * h;
            let (rho_a, ei) = (m0 + (m1 - m0) * x / l, ei0 + (ei1 - ei0) * x / l);
            // Hermite shape functions of w(s) with dofs (w0, w0', w1, w1').
            let nn = [
                1.0 - 3.0 * s * s + 2.0 * s * s * s,
                h * (s - 2.0 * s * s + s * s * s),
                3.0 * s * s - 2.0 * s * s * s,
                h * (-s * s + s * s * s),
            ];
            let dd = [
                (-6.0 + 12.0 * s) / (h * h),
                (-4.0 + 6.0 * s) / h,
                (6.0 - 12.0 * s) / (h * h),
                (-2.0 + 6.0 * s) / h,
            ];
            for i in 0..4 {
                for j in 0..4 {
                    ke[i][j] += 0.5 * w * h * ei * dd[i] * dd[j];
                    me[i][j] += 0.5 * w * h * rho_a * nn[i] * nn[j];
                }
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                // Element dofs 2e-2.. (node e) and 2e.. (node e+1), minus the clamped node 0.
                let (gi, gj) = (2 * e + i, 2 * e + j);
                if gi >= 2 && gj >= 2 {
                    k[(gi - 2, gj - 2)] += ke[i][j];
                    m[(gi - 2, gj - 2)] += me[i][j];
                }
            }
        }
    }
    let l_chol = m.cholesky().unwrap().l();
    let li = l_chol.try_inverse().unwrap();
    let s = &li * k * li.transpose();
    let mut w: Vec<f64> = ((&s + s.transpose()) * 0.5)
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.sqrt())
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

#[test]
fn a_tapered_cantilever_has_the_frequencies_of_an_independent_finite_element_model() {
    // rho A and E I falling linearly to half and a quarter at the tip, given as a two-row table
    // in a model file.
    let (l, m0, m1, ei0, ei1) = (4.0, 6.0, 3.0, 2.0e4, 5.0e3);
    let text = format!(
        "[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\nname = \"blade\"\nkind = \"beam\"\n\
         fixed = true\nlength = {l}\nshape_functions = [\"CF1\", \"CF2\", \"CF3\", \"CF4\", \"CF5\", \"CF6\", \"CF7\", \"CF8\"]\n\
         section_table = {{ xi = [0.0, 1.0], rho_A = [{m0}, {m1}], EI = [{ei0}, {ei1}] }}\n"
    );
    let model = Model::from_str(&text, "tapered.toml").unwrap_or_else(|e| panic!("{e}"));
    let ig = Integrals::of_body(&model.bodies[0]);
    assert!(rel(ig.mass, 0.5 * (m0 + m1) * l) < 1e-14, "{}", ig.mass);
    let ritz = ig.natural_frequencies();
    // 60 elements: the FE frequencies have converged to 1e-8 (a uniform beam's first one is
    // the closed form's to 7e-9); finer meshes lose digits to the stiffness matrix's condition.
    let fe = tapered_fe_frequencies(l, m0, m1, ei0, ei1, 60);
    for k in 0..3 {
        let e = rel(ritz[k], fe[k]);
        println!(
            "tapered cantilever mode {}: Ritz {:.8} rad/s, FE {:.8} rad/s ({e:.1e})",
            k + 1,
            ritz[k],
            fe[k]
        );
        // The Ritz values of eight uniform-beam functions bound the tapered beam's from above,
        // within the functions' truncation (4.8e-8, 2.6e-6, 7.0e-6 for the first three).
        assert!(
            e < 2e-5 && ritz[k] >= fe[k] * (1.0 - 1e-8),
            "mode {}: {} vs {}",
            k + 1,
            ritz[k],
            fe[k]
        );
    }
    // And the FE model itself gives a uniform beam's closed-form first frequency.
    let uniform = 1.875_104_068_711_96_f64.powi(2) * (ei0 / (m0 * l.powi(4))).sqrt();
    let fe_uniform = tapered_fe_frequencies(l, m0, m0, ei0, ei0, 60)[0];
    assert!(rel(fe_uniform, uniform) < 1e-7, "{fe_uniform} vs {uniform}");
}
