//! The first-order substructure matrices (eqs. 35-41, `first_order::substructure`) checked
//! against a numerical linearization of the full nonlinear equations (18*) with the loads (28):
//! the residual `Mass(q) nu_dot - rhs(V, w, q, p) - loads(q, f)` is built from
//! `nonlinear::Substructure` and an independent load formula, and differentiated by central
//! differences about random zero-order states. Every named matrix of (36) is compared as its own
//! block, so a failing term is named. The kinematic rows (38) are checked against the exact
//! attitude and position kinematics.

use flexmb_runtime::first_order::substructure::{
    FirstOrderSubstructure, ForcePoint, TorquePoint, ZeroOrderMotion,
};
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::kinematics::skew;
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Substructure;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

mod common;
use common::BEAM_YZ;

const RIGID: &str = r#"
[simulation]
t_end = 1.0
output_step = 0.1
[[body]]
name = "block"
kind = "rigid"
mass = 3.0
center_of_mass = [0.1, -0.2, 0.05]
inertia = [[2.0, 0.1, -0.05], [0.1, 3.0, 0.2], [-0.05, 0.2, 4.0]]
"#;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
    fn vec3(&mut self, s: f64) -> Vector3<f64> {
        Vector3::new(self.next() * s, self.next() * s, self.next() * s)
    }
}

fn inline(text: &str) -> Model {
    Model::from_str(text, "inline.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn three_beam() -> Model {
    let path = format!("{}/../models/three_beam.toml", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A random point on the body: along the beam within its range, off the axis a little.
fn random_point(ig: &Integrals, rng: &mut Lcg) -> Vector3<f64> {
    match &ig.basis {
        Some(b) => {
            let xi = b.xi[0] + (rng.next() + 0.5) * (b.xi[1] - b.xi[0]);
            Vector3::new(xi * b.length, 0.05 * rng.next(), 0.05 * rng.next())
        }
        None => rng.vec3(0.6),
    }
}

fn random_motion(rng: &mut Lcg) -> ZeroOrderMotion {
    ZeroOrderMotion {
        v0: rng.vec3(4.0),
        w0: rng.vec3(2.0),
        v0_dot: rng.vec3(6.0),
        w0_dot: rng.vec3(4.0),
    }
}

/// The variables the residual depends on besides `nu_dot`: `[V, w, q, p, f_1..f_nf, m_1..m_nm]`.
struct Vars {
    n: usize,
    nf: usize,
    nm: usize,
}
impl Vars {
    fn len(&self) -> usize {
        6 + 2 * self.n + 3 * (self.nf + self.nm)
    }
    fn v(&self) -> usize {
        0
    }
    fn w(&self) -> usize {
        3
    }
    fn q(&self) -> usize {
        6
    }
    fn p(&self) -> usize {
        6 + self.n
    }
    fn f(&self) -> usize {
        6 + 2 * self.n
    }
}

fn v3(y: &DVector<f64>, i: usize) -> Vector3<f64> {
    Vector3::new(y[i], y[i + 1], y[i + 2])
}

/// `Mass(q) nu_dot - rhs(V, w, q, p) - loads(q, f)`, dim 6 + n_q, with the loads of eq. (28)
/// written out here: `F = sum f_i`, `M = sum (r_i + Phi(r_i) q) x f_i + sum m_j`,
/// `Q = sum Phi(r_i)^T f_i + sum Psi(r_j)^T m_j`.
fn residual(
    sub: &Substructure,
    fo: &FirstOrderSubstructure,
    vars: &Vars,
    y: &DVector<f64>,
    nu_dot: &DVector<f64>,
) -> DVector<f64> {
    let n = vars.n;
    let q: Vec<f64> = y.rows(vars.q(), n).iter().copied().collect();
    let p: Vec<f64> = y.rows(vars.p(), n).iter().copied().collect();
    let inr = sub.inertia(&q);
    let mut mass = DMatrix::zeros(6 + n, 6 + n);
    sub.mass_matrix_inplace(&inr, &mut mass);
    let mut rhs = DVector::zeros(6 + n);
    sub.rhs_inplace(&inr, &v3(y, vars.v()), &v3(y, vars.w()), &q, &p, &mut rhs);
    let qv = DVector::from_column_slice(&q);
    let mut loads = DVector::zeros(6 + n);
    for (i, fp) in fo.forces.iter().enumerate() {
        let f = v3(y, vars.f() + 3 * i);
        let u = &fp.phi * &qv;
        let arm = fp.r + Vector3::new(u[0], u[1], u[2]);
        let mom = arm.cross(&f);
        for k in 0..3 {
            loads[k] += f[k];
            loads[3 + k] += mom[k];
        }
        let gen = fp.phi.tr_mul(&DVector::from_column_slice(f.as_slice()));
        for k in 0..n {
            loads[6 + k] += gen[k];
        }
    }
    for (j, tp) in fo.torques.iter().enumerate() {
        let m = v3(y, vars.f() + 3 * (vars.nf + j));
        for k in 0..3 {
            loads[3 + k] += m[k];
        }
        let gen = tp.psi.tr_mul(&DVector::from_column_slice(m.as_slice()));
        for k in 0..n {
            loads[6 + k] += gen[k];
        }
    }
    mass * nu_dot - rhs - loads
}

/// The zero-order point `y0` and `nu0_dot`.
fn base(fo: &FirstOrderSubstructure, vars: &Vars) -> (DVector<f64>, DVector<f64>) {
    let z = &fo.zero;
    let mut y = DVector::zeros(vars.len());
    y.fixed_rows_mut::<3>(vars.v()).copy_from(&z.v0);
    y.fixed_rows_mut::<3>(vars.w()).copy_from(&z.w0);
    for (i, f) in fo.forces.iter().enumerate() {
        y.fixed_rows_mut::<3>(vars.f() + 3 * i).copy_from(&f.f0);
    }
    for (j, t) in fo.torques.iter().enumerate() {
        y.fixed_rows_mut::<3>(vars.f() + 3 * (vars.nf + j))
            .copy_from(&t.m0);
    }
    let mut nu_dot = DVector::zeros(6 + vars.n);
    nu_dot.fixed_rows_mut::<3>(0).copy_from(&z.v0_dot);
    nu_dot.fixed_rows_mut::<3>(3).copy_from(&z.w0_dot);
    (y, nu_dot)
}

/// `-dR/dy` by central differences, one column per variable, steps `h * scale_k`.
fn fd_jacobian(
    sub: &Substructure,
    fo: &FirstOrderSubstructure,
    vars: &Vars,
    h: f64,
) -> DMatrix<f64> {
    let (y0, nu_dot) = base(fo, vars);
    let mut jac = DMatrix::zeros(6 + vars.n, vars.len());
    for k in 0..vars.len() {
        // Natural sizes: velocities ~ 1, elastic coordinates ~ 1 cm, loads ~ 10.
        let scale = if k < vars.q() {
            1.0
        } else if k < vars.f() {
            1e-2
        } else {
            10.0
        };
        let step = h * scale;
        let mut yp = y0.clone();
        let mut ym = y0.clone();
        yp[k] += step;
        ym[k] -= step;
        let d = (residual(sub, fo, vars, &yp, &nu_dot) - residual(sub, fo, vars, &ym, &nu_dot))
            / (2.0 * step);
        jac.column_mut(k).copy_from(&(-d));
    }
    jac
}

fn dm3(a: &Matrix3<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(3, 3, a.as_slice())
}

/// Relative difference `|a - b| / |b|`, with `floor` as the smallest `|b|` (absolute for
/// blocks that vanish).
fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>, floor: f64) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).norm() / b.norm().max(floor)
}

/// All checks of the dynamic rows for one body and one zero-order point; returns the worst
/// relative difference over the blocks at step `h`, and the block's name.
fn check_dynamic_rows(
    label: &str,
    fo: &FirstOrderSubstructure,
    h: f64,
    tol: f64,
) -> (f64, &'static str) {
    let sub = Substructure::new(fo.ig.clone());
    let n = fo.n_q();
    let vars = Vars {
        n,
        nf: fo.forces.len(),
        nm: fo.torques.len(),
    };
    let jac = fd_jacobian(&sub, fo, &vars, h);
    let floor = 1e-9 * jac.norm();
    let (rv, rw, rp) = (0, 3, 6);
    let blk = |r: usize, nr: usize, c: usize, nc: usize| jac.view((r, c), (nr, nc)).into_owned();
    let (cv, cw, cq, cp, cf) = (vars.v(), vars.w(), vars.q(), vars.p(), vars.f());

    // Each named matrix of (36) enters C_s1 with a minus sign.
    let blocks: Vec<(&'static str, DMatrix<f64>, DMatrix<f64>)> = vec![
        ("-m w0~ (35a, V1)", dm3(&fo.c_vv()), blk(rv, 3, cv, 3)),
        ("Gamma_s (35a, w1)", dm3(&fo.gamma_s()), -blk(rv, 3, cw, 3)),
        ("Aleph_s (35a, q)", fo.aleph_s(), -blk(rv, 3, cq, n)),
        ("-2 w0~ Phibar (35a, p)", fo.c_vp(), blk(rv, 3, cp, n)),
        ("-S0~ w0~ (35b, V1)", dm3(&fo.c_wv()), blk(rw, 3, cv, 3)),
        ("Delta_s (35b, w1)", dm3(&fo.delta_s()), -blk(rw, 3, cw, 3)),
        ("Xi_s (35b, q)", fo.xi_s(), -blk(rw, 3, cq, n)),
        ("-2 Phihat(w0) (35b, p)", fo.c_wp(), blk(rw, 3, cp, n)),
        ("-Phibar^T w0~ (35c, V1)", fo.c_pv(), blk(rp, n, cv, 3)),
        ("Upsilon_s (35c, w1)", fo.upsilon_s(), -blk(rp, n, cw, 3)),
        ("K-hat_s (35c, q)", fo.k_hat_s(), -blk(rp, n, cq, n)),
        ("-2 Htilde(w0) (35c, p)", fo.c_pp(), blk(rp, n, cp, n)),
    ];
    let mut worst = (0.0f64, "");
    let mut track = |e: f64, name: &'static str| {
        if e > worst.0 {
            worst = (e, name);
        }
    };
    for (name, closed, fd) in &blocks {
        if fd.is_empty() {
            continue;
        }
        let e = rel(closed, fd, floor);
        track(e, name);
        assert!(
            e < tol,
            "{label}: {name} differs from the linearization of (18*) by {e:.3e}\n\
             closed form {closed}\nfinite differences {fd}"
        );
    }

    // The assembled C_s1 holds the same blocks in its dynamic rows; U1 and beta1 do not enter.
    let c = fo.c_s1();
    let dyn_rows = c.rows(6 + n, 6 + n).into_owned();
    assert_eq!(
        dyn_rows.columns(0, 6).norm(),
        0.0,
        "{label}: U1, beta1 columns"
    );
    let mut fd_c = DMatrix::zeros(6 + n, 6 + 2 * n + 6);
    fd_c.columns_mut(6, n).copy_from(&jac.columns(cq, n));
    fd_c.columns_mut(6 + n, 6).copy_from(&jac.columns(cv, 6));
    fd_c.columns_mut(12 + n, n).copy_from(&jac.columns(cp, n));
    let e = rel(&dyn_rows, &fd_c, floor);
    track(e, "C_s1 dynamic rows");
    assert!(e < tol, "{label}: assembled C_s1 dynamic rows {e:.3e}");

    // B_s1 (41c): the dynamic rows are the derivatives with respect to the first-order loads.
    let b = fo.b_s1();
    assert_eq!(b.rows(0, 6 + n).norm(), 0.0, "{label}: B_s1 kinematic rows");
    let e = rel(
        &b.rows(6 + n, 6 + n).into_owned(),
        &jac.columns(cf, fo.n_f()).into_owned(),
        1.0,
    );
    track(e, "B_s1");
    assert!(e < tol, "{label}: B_s1 {e:.3e}");

    // delta (all 6 + n rows) is minus the zero-order residual; no differences involved.
    let (y0, nu_dot) = base(fo, &vars);
    let r0 = residual(&sub, fo, &vars, &y0, &nu_dot);
    let d = fo.delta();
    let e = (&d + &r0).norm() / r0.norm().max(1.0);
    assert!(e < 1e-12, "{label}: delta {e:.3e}\n{d}\n{r0}");
    let ds1 = fo.delta_s1();
    let e = (&ds1 + r0.rows(6, n)).norm() / r0.norm().max(1.0);
    assert!(e < 1e-12, "{label}: delta_s1 {e:.3e}");
    let d_s1 = fo.d_s1();
    assert_eq!(d_s1.rows(0, 6 + n).norm(), 0.0);
    assert_eq!(d_s1.rows(6 + n, 6 + n), d.rows(0, 6 + n));

    // Mass(0) (41a): the residual's derivative with respect to nu_dot at q = 0.
    let inr = sub.inertia(&vec![0.0; n]);
    let mut m0 = DMatrix::zeros(6 + n, 6 + n);
    sub.mass_matrix_inplace(&inr, &mut m0);
    let m_s1 = fo.m_s1();
    assert!((m_s1.view((6 + n, 6 + n), (6 + n, 6 + n)) - &m0).norm() <= 1e-14 * m0.norm());
    assert_eq!(
        m_s1.view((0, 0), (6 + n, 6 + n)),
        DMatrix::<f64>::identity(6 + n, 6 + n)
    );
    assert_eq!(m_s1.view((0, 6 + n), (6 + n, 6 + n)).norm(), 0.0);
    worst
}

/// A first-order substructure at a random zero-order point, with `extra` random forces and
/// torques besides the given ones.
fn random_case<'a>(
    ig: &'a Integrals,
    rng: &mut Lcg,
    mut forces: Vec<ForcePoint>,
    mut torques: Vec<TorquePoint>,
    extra: usize,
) -> FirstOrderSubstructure<'a> {
    for _ in 0..extra {
        let r = random_point(ig, rng);
        forces.push(ForcePoint::on_body(ig, r, rng.vec3(20.0)));
        let r = random_point(ig, rng);
        torques.push(TorquePoint::on_body(ig, r, rng.vec3(10.0)));
    }
    FirstOrderSubstructure::new(ig, random_motion(rng), forces, torques)
}

#[test]
fn beam_bending_in_y_and_z_matches_the_linearized_nonlinear_equations() {
    let model = inline(BEAM_YZ);
    let ig = Integrals::of_body(&model.bodies[0]);
    assert_eq!(ig.n_q, 4);
    let mut rng = Lcg(7);
    for trial in 0..5 {
        let fo = random_case(&ig, &mut rng, vec![], vec![], 2);
        let w = check_dynamic_rows(&format!("beam yz #{trial}"), &fo, 1e-3, 1e-7);
        println!("beam yz #{trial}: worst {:.2e} ({})", w.0, w.1);
    }
}

#[test]
fn rigid_body_matches_the_linearized_nonlinear_equations() {
    let model = inline(RIGID);
    let ig = Integrals::of_body(&model.bodies[0]);
    assert_eq!(ig.n_q, 0);
    let mut rng = Lcg(11);
    for trial in 0..5 {
        let fo = random_case(&ig, &mut rng, vec![], vec![], 2);
        assert_eq!(fo.n_x(), 12);
        let w = check_dynamic_rows(&format!("rigid #{trial}"), &fo, 1e-3, 1e-7);
        println!("rigid #{trial}: worst {:.2e} ({})", w.0, w.1);
    }
}

#[test]
fn three_beam_bodies_match_the_linearized_nonlinear_equations() {
    let model = three_beam();
    let mut rng = Lcg(3);
    for (s, body) in model.bodies.iter().enumerate() {
        let ig = Integrals::of_body(body);
        // The example's actuators and torquer on this body, with random zero-order loads.
        let forces: Vec<ForcePoint> = model
            .actuators
            .iter()
            .filter(|a| a.body == s)
            .map(|a| ForcePoint::on_body(&ig, a.point, a.direction * 5.0 * rng.next()))
            .collect();
        let torques: Vec<TorquePoint> = model
            .torquers
            .iter()
            .filter(|t| t.body == s)
            .map(|t| TorquePoint::on_body(&ig, t.point, t.axis * 100.0))
            .collect();
        assert_eq!(forces.len(), 2);
        for trial in 0..3 {
            let fo = random_case(&ig, &mut rng, forces.clone(), torques.clone(), 1);
            let w = check_dynamic_rows(&format!("{} #{trial}", body.name), &fo, 1e-3, 1e-7);
            println!("{} #{trial}: worst {:.2e} ({})", body.name, w.0, w.1);
        }
    }
}

#[test]
fn agreement_does_not_depend_on_the_step_size() {
    // Along each coordinate the residual is at most quadratic (q enters J(q) and H-bar(w) q,
    // w enters w~^2 S, w~ J w, Phihat(w)^T w), so central differences are exact up to round-off:
    // two step sizes a factor 100 apart must both agree with the closed forms.
    let model = inline(BEAM_YZ);
    let ig = Integrals::of_body(&model.bodies[0]);
    let mut rng = Lcg(21);
    let fo = random_case(&ig, &mut rng, vec![], vec![], 2);
    let a = check_dynamic_rows("beam yz, h = 1e-3", &fo, 1e-3, 1e-8);
    let b = check_dynamic_rows("beam yz, h = 1e-5", &fo, 1e-5, 1e-7);
    println!(
        "worst: h = 1e-3 {:.2e} ({}), h = 1e-5 {:.2e} ({})",
        a.0, a.1, b.0, b.1
    );
}

#[test]
fn directional_derivative_error_is_second_order_truncation() {
    // Along a direction that moves every variable at once the residual is a polynomial of
    // degree 4 (w~ J2(q) w), so the central difference has an O(h^2) truncation error: halving h
    // divides the difference to the closed form by 4, and Richardson extrapolation removes it.
    // A wrong term would leave an h-independent difference instead.
    let model = inline(BEAM_YZ);
    let ig = Integrals::of_body(&model.bodies[0]);
    let mut rng = Lcg(5);
    let fo = random_case(&ig, &mut rng, vec![], vec![], 1);
    let sub = Substructure::new(ig.clone());
    let n = ig.n_q;
    let vars = Vars {
        n,
        nf: fo.forces.len(),
        nm: fo.torques.len(),
    };
    let (y0, nu_dot) = base(&fo, &vars);
    let mut dir = DVector::zeros(vars.len());
    for k in 0..vars.len() {
        dir[k] = rng.next() * if k < vars.q() { 2.0 } else { 0.05 };
    }
    // The closed-form prediction: C_dyn x + B_dyn f1 with x, f1 the direction's components.
    let mut x = DVector::zeros(fo.n_x());
    x.rows_mut(6, n).copy_from(&dir.rows(vars.q(), n));
    x.rows_mut(6 + n, 6).copy_from(&dir.rows(vars.v(), 6));
    x.rows_mut(12 + n, n).copy_from(&dir.rows(vars.p(), n));
    let f1 = dir.rows(vars.f(), fo.n_f()).into_owned();
    let pred = (fo.c_s1() * &x + fo.b_s1() * &f1)
        .rows(6 + n, 6 + n)
        .into_owned();
    let central = |h: f64| {
        let d = (residual(&sub, &fo, &vars, &(&y0 + &dir * h), &nu_dot)
            - residual(&sub, &fo, &vars, &(&y0 - &dir * h), &nu_dot))
            / (2.0 * h);
        -d
    };
    let h = 0.05;
    let (d1, d2) = (central(h), central(h / 2.0));
    let e1 = (&d1 - &pred).norm() / pred.norm();
    let e2 = (&d2 - &pred).norm() / pred.norm();
    let richardson = (&d2 * 4.0 - &d1) / 3.0;
    let er = (&richardson - &pred).norm() / pred.norm();
    println!(
        "h = {h}: {e1:.3e}, h/2: {e2:.3e}, ratio {:.3}, Richardson {er:.3e}",
        e1 / e2
    );
    assert!(
        e1 > 1e-9,
        "the direction should show truncation error: {e1:.3e}"
    );
    assert!((e1 / e2 - 4.0).abs() < 0.05, "ratio {}", e1 / e2);
    assert!(er < 1e-10, "Richardson {er:.3e}");
}

#[test]
fn printed_aleph_and_xi_fail_the_linearization() {
    // The print puts sum f~_i0 Phi(r_i) in Aleph_s (translation row); the test must see that.
    let model = inline(BEAM_YZ);
    let ig = Integrals::of_body(&model.bodies[0]);
    let mut rng = Lcg(9);
    let fo = random_case(&ig, &mut rng, vec![], vec![], 2);
    let sub = Substructure::new(ig.clone());
    let n = ig.n_q;
    let vars = Vars {
        n,
        nf: fo.forces.len(),
        nm: fo.torques.len(),
    };
    let jac = fd_jacobian(&sub, &fo, &vars, 1e-4);
    let aleph_fd = -jac.view((0, vars.q()), (3, n)).into_owned();
    let xi_fd = -jac.view((3, vars.q()), (3, n)).into_owned();
    let mut force_term = DMatrix::zeros(3, n);
    for f in &fo.forces {
        force_term += dm3(&skew(&f.f0)) * &f.phi;
    }
    let printed_aleph = fo.aleph_s() + &force_term;
    let xi_without = fo.xi_s() - &force_term;
    let ea = rel(&printed_aleph, &aleph_fd, 1e-9);
    let ex = rel(&xi_without, &xi_fd, 1e-9);
    println!("printed Aleph: {ea:.3e}; Xi without the force term: {ex:.3e}");
    assert!(ea > 1e-2, "printed Aleph passes: {ea:.3e}");
    assert!(ex > 1e-2, "Xi without the force term passes: {ex:.3e}");
    // And the printed Xi brace read literally, (V0~ w0~ - V0~) in place of ((V0~ w0)~ - V0_dot~):
    let z = &fo.zero;
    let wrong = fo.xi_s() - dm3(&(skew(&(skew(&z.v0) * z.w0)) - skew(&z.v0_dot))) * &ig.phi_bar
        + dm3(&(skew(&z.v0) * skew(&z.w0) - skew(&z.v0))) * &ig.phi_bar;
    assert!(rel(&wrong, &xi_fd, 1e-9) > 1e-2);
}

#[test]
fn kinematic_rows_match_the_exact_kinematics() {
    // (38): C = exp(-eps beta1~) C0, R = R0 + eps C0^T U1 with R_dot = C^T V, C_dot = -w~ C
    // (eq. 19); the first-order rates are the eps-derivatives, by symmetric differences.
    let model = inline(BEAM_YZ);
    let ig = Integrals::of_body(&model.bodies[0]);
    let mut rng = Lcg(13);
    for trial in 0..5 {
        let fo = random_case(&ig, &mut rng, vec![], vec![], 0);
        let n = ig.n_q;
        let z = fo.zero;
        let c0 = *Rotation3::new(rng.vec3(3.0)).matrix();
        let (u1, beta1, v1, w1) = (rng.vec3(1.0), rng.vec3(1.0), rng.vec3(1.0), rng.vec3(1.0));
        let q: Vec<f64> = (0..n).map(|_| rng.next()).collect();
        let p: Vec<f64> = (0..n).map(|_| rng.next()).collect();
        let rates = |eps: f64| {
            let c = Rotation3::new(-eps * beta1).matrix() * c0;
            let r_minus_r0 = eps * c0.transpose() * u1;
            let r_dot = c.transpose() * (z.v0 + eps * v1);
            let r0_dot = c0.transpose() * z.v0;
            let c0_dot = -skew(&z.w0) * c0;
            let u1_dot = (c0_dot * r_minus_r0 + c0 * (r_dot - r0_dot)) / eps;
            let e = c * c0.transpose();
            let e_dot = -skew(&(z.w0 + eps * w1)) * e + e * skew(&z.w0);
            let k: Matrix3<f64> = -(e_dot - e_dot.transpose()) / (2.0 * eps);
            (u1_dot, Vector3::new(k[(2, 1)], k[(0, 2)], k[(1, 0)]))
        };
        let eps = 1e-5;
        let (a, b) = (rates(eps), rates(-eps));
        let (u1_dot, beta1_dot) = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);

        let mut x = DVector::zeros(fo.n_x());
        x.fixed_rows_mut::<3>(0).copy_from(&u1);
        x.fixed_rows_mut::<3>(3).copy_from(&beta1);
        x.rows_mut(6, n).copy_from(&DVector::from_column_slice(&q));
        x.fixed_rows_mut::<3>(6 + n).copy_from(&v1);
        x.fixed_rows_mut::<3>(9 + n).copy_from(&w1);
        x.rows_mut(12 + n, n)
            .copy_from(&DVector::from_column_slice(&p));
        let xd = fo.c_s1() * &x;
        let eu = (Vector3::new(xd[0], xd[1], xd[2]) - u1_dot).norm() / u1_dot.norm();
        let eb = (Vector3::new(xd[3], xd[4], xd[5]) - beta1_dot).norm() / beta1_dot.norm();
        let eq = (xd.rows(6, n) - DVector::from_column_slice(&p)).norm();
        println!("kinematics #{trial}: U1_dot {eu:.2e}, beta1_dot {eb:.2e}");
        assert!(eu < 1e-8, "U1_dot (38a) {eu:.3e}");
        assert!(eb < 1e-8, "beta1_dot (38b) {eb:.3e}");
        assert_eq!(eq, 0.0, "q_dot = p");
    }
}
