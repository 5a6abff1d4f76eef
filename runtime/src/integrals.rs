//! The constant substructure matrices: mass integrals of eqs. (5a), (14), (83)-(86a) and the
//! stiffness matrix of eqs. (16), (86b), computed once per body.
//!
//! The kinetic energy (13) of a body is exact for `u = Phi q` once these integrals are known; the
//! `omega`-dependent ones (`Phi-hat`, `H-tilde`, `H-bar`) are linear or quadratic in `omega` and
//! are stored as the constant matrices that multiply its components.
//!
//! A beam (Sec. VIII) is an Euler-Bernoulli line along body x: `r = l [xi 0 0]^T`,
//! `dm = rho A l dxi`, and the displacement `u = Phi(xi) q` has no x component. The cross-section
//! enters only through its rotary inertia in `J_s0` (the `d^2/8`, `d^2/16` terms of (83)): every
//! other integral is linear in the section coordinates, whose first moments vanish. All integrals
//! are taken with the composite Gauss-Legendre rule of [`crate::quadrature`], split at the
//! beam's interior origin, to about 1e-14 relative.

use crate::model::{Beam, BendDir, Body, BodyKind, Modal, Rigid};
use crate::scalar::{Lift, Scalar};
use crate::shape::BeamBasis;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The tilde operator (defined with the attitude kinematics): `skew(a) * b = a x b`.
pub use crate::kinematics::skew;

pub use crate::limits::ROUNDOFF;

/// The constant integrals of one substructure (eqs. 5a, 14, 16). SI units; `q` in m.
///
/// The numbers are `N`: `f64` on the generic path; the build-time generator's symbolic scalar
/// when it traces the nonlinear formulation, whose inputs they then are
/// ([`Integrals::map_numbers`]).
#[derive(Debug, Clone)]
pub struct Integrals<N: Scalar = f64> {
    /// `m_s = int rho dD` (kg), eq. (5a).
    pub mass: N,
    /// `S_s0 = int rho r dD` (kg m), the first moment; `S-tilde_s0` of (14) is `skew(s0)`.
    pub s0: Vector3<N>,
    /// `J_s0 = int rho r~^T r~ dD = int rho (r^T r I - r r^T) dD` (kg m^2), eq. (14), about the
    /// body-axes origin; for a beam it includes the cross-section rotary inertia
    /// `rho l diag(I_y + I_z, I_y, I_z)`.
    pub j0: Matrix3<N>,
    /// Number of elastic coordinates `n_q` (0 for a rigid body).
    pub n_q: usize,
    /// `Phi-bar = int rho Phi dD` (kg), dim 3 x n_q, eq. (14).
    pub phi_bar: DMatrix<N>,
    /// `Phi-tilde = int rho r~ Phi dD` (kg m), dim 3 x n_q, eq. (14).
    pub phi_tilde: DMatrix<N>,
    /// `Phi-hat_k = int rho r~ e_k~ Phi dD` (kg m), dim 3 x n_q each, so that
    /// `Phi-hat(omega) = int rho r~ omega~ Phi dD = sum_k omega_k phi_hat[k]`, eq. (14).
    pub phi_hat: [DMatrix<N>; 3],
    /// `N_ab = int rho phi_a phi_b^T dD` (kg), dim n_q x n_q, where `phi_a^T` is row `a` of `Phi`.
    /// `N_ba = N_ab^T`. `H-bar` is built from these.
    pub n: [[DMatrix<N>; 3]; 3],
    /// `M_s = int rho Phi^T Phi dD = sum_a N_aa` (kg), dim n_q x n_q, eqs. (14), (86a);
    /// symmetric positive definite for independent functions.
    pub m_q: DMatrix<N>,
    /// `K_s = [Phi, Phi]` (N/m), dim n_q x n_q, eqs. (16), (86b): block-diagonal over the bending
    /// directions, each block `E I / l^3 int phi'' phi''^T dxi` (`I = I_z` for `Y`, `I_y` for `Z`).
    pub k_q: DMatrix<N>,
    /// First moments `P_ab = int rho r_a phi_b dD` (kg m), n_q-vectors (`phi_b` = row b of Phi),
    /// the building blocks of the q-dependent `S_s`, `J_s` of the full nonlinear model (eq. 18).
    pub first_moments: [[DVector<N>; 3]; 3],
    /// `H-tilde_k = int rho Phi^T e_k~ Phi dD` (kg), dim n_q x n_q each, skew-symmetric, so that
    /// `H-tilde(omega) = sum_k omega_k h_tilde[k]`, eq. (14).
    pub h_tilde: [DMatrix<N>; 3],
    /// Shape functions of a beam (`None` for a rigid body), for `Phi` and `Psi` at points.
    pub basis: Option<BeamBasis>,
    /// Geometric (centrifugal) stiffness per unit `omega_y^2 + omega_z^2` (kg), dim n_q x n_q
    /// (docs/derivation.md "Centrifugal stiffening"): the beam spinning at `omega`
    /// carries the axial force `P(x) = (omega_y^2 + omega_z^2) rho A (x_e^2 - x^2) / 2` (`x_e` the
    /// end on the side of `x`), whose foreshortening energy `1/2 int P (u_y'^2 + u_z'^2) dx` is
    /// `1/2 (omega_y^2 + omega_z^2) q^T k_g q` with
    /// `k_g = rho A l / 2 int (xi_e^2 - xi^2) dphi/dxi dphi/dxi^T dxi` in every bending block.
    pub k_g: DMatrix<N>,
    /// Modal structural damping `C_s = M_s V diag(2 zeta_k omega_k) V^T M_s` (N s/m), dim
    /// n_q x n_q, symmetric positive semi-definite: `V` the clamped modes of `K_s v = omega^2
    /// M_s v` scaled to `V^T M_s V = I`, so that mode `k` decays at the ratio `zeta_k` of the
    /// beam's `damping_ratio`. Its force `-C_s p` joins the elastic rows of eq. (18); zero (and
    /// absent from the generated code) for an undamped body.
    pub c_q: DMatrix<N>,
    /// Whether `c_q` is not zero (structural: decided by the model's `damping_ratio`), so that
    /// an undamped body's equations skip its product.
    pub damped: bool,
    /// The nodes of a modal body (`kind = "modal"`): position (body axes), `Phi` and `Psi` there
    /// (3 x n_q each); empty for beams and rigid bodies.
    pub nodes: Vec<(Vector3<f64>, DMatrix<f64>, DMatrix<f64>)>,
}

/// Snaps the integrals of one beam that vanish exactly (a first moment about the middle of a
/// symmetric beam, `int phi_i phi_j dm` of mass-orthogonal modes, `int phi_i'' phi_j''` of
/// eigenfunctions, ...) but come out of the quadrature as `1e-16`-sized round-off. Left as they
/// are, those constants enter every generated function as live terms ("terms that vanish
/// for the scene's constants are absent") and hide the mass matrices' structural zeros from the
/// generated LDL^T; both paths use the snapped values, so they still agree to rounding.
///
/// Every integral here is `int f g dm` (or a signed sum of such) with `f, g` among `1`, `r_x`
/// and the components `phi_bi` of `Phi`, so `|int f g dm| <= ||f|| ||g||` (Cauchy-Schwarz, `dm`
/// positive) bounds it by the norms `||1|| = sqrt(m)`, `||r_x|| = sqrt(int r_x^2 dm)`,
/// `||phi_bi|| = sqrt(N_bb[i][i])`; an entry is zero when it is at most [`ROUNDOFF`] times its
/// bound. The stiffness-like matrices are Gram matrices of `phi''` (weight 1) and `phi'` (weight
/// `xi_e^2 - xi^2 >= 0`), bounded by `sqrt(G_ii G_jj)`.
struct Roundoff {
    tol: f64,
    one: f64,
    rx: f64,
    /// `||phi_bi||`, one vector per direction `b`.
    phi: [DVector<f64>; 3],
}

impl Roundoff {
    fn new(tol: f64, mass: f64, int_rx2: f64, n: &[[DMatrix<f64>; 3]; 3]) -> Roundoff {
        Roundoff {
            tol,
            one: mass.max(0.0).sqrt(),
            rx: int_rx2.max(0.0).sqrt(),
            phi: std::array::from_fn(|b| n[b][b].diagonal().map(|d| d.max(0.0).sqrt())),
        }
    }

    fn zero_below(&self, value: &mut f64, bound: f64) {
        if value.abs() <= self.tol * bound {
            *value = 0.0;
        }
    }

    fn snap_matrix(&self, m: &mut DMatrix<f64>, bound: impl Fn(usize, usize) -> f64) {
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                self.zero_below(&mut m[(i, j)], bound(i, j));
            }
        }
    }

    /// The bound of `int c phi dm` for a 3 x 3 matrix `c` linear in `r` (`r~`, `r~ e_k~`), with
    /// `|r_x|` standing for `||r_x||`: `sum_b |c_ab| ||phi_bi||`.
    fn skew_bound(&self, c: &Matrix3<f64>, a: usize, i: usize) -> f64 {
        (0..3).map(|b| c[(a, b)].abs() * self.phi[b][i]).sum()
    }

    #[allow(clippy::too_many_arguments)]
    fn snap(
        &self,
        s0: &mut Vector3<f64>,
        phi_bar: &mut DMatrix<f64>,
        phi_tilde: &mut DMatrix<f64>,
        phi_hat: &mut [DMatrix<f64>; 3],
        n: &mut [[DMatrix<f64>; 3]; 3],
        first_moments: &mut [[DVector<f64>; 3]; 3],
        h_tilde: &mut [DMatrix<f64>; 3],
        gram: [&mut DMatrix<f64>; 2],
    ) {
        self.zero_below(&mut s0.x, self.one * self.rx);
        self.snap_matrix(phi_bar, |a, i| self.one * self.phi[a][i]);
        let r_skew = skew(&Vector3::new(self.rx, 0.0, 0.0));
        self.snap_matrix(phi_tilde, |a, i| self.skew_bound(&r_skew, a, i));
        let e_skew = [
            skew(&Vector3::x()),
            skew(&Vector3::y()),
            skew(&Vector3::z()),
        ];
        for (k, m) in phi_hat.iter_mut().enumerate() {
            let c = r_skew * e_skew[k];
            self.snap_matrix(m, |a, i| self.skew_bound(&c, a, i));
        }
        for (a, n_a) in n.iter_mut().enumerate() {
            for (b, n_ab) in n_a.iter_mut().enumerate() {
                self.snap_matrix(n_ab, |i, j| self.phi[a][i] * self.phi[b][j]);
            }
        }
        // r = (l xi, 0, 0): only P_xb = int r_x phi_b dm is not identically zero.
        for (b, p) in first_moments[0].iter_mut().enumerate() {
            for (i, v) in p.iter_mut().enumerate() {
                self.zero_below(v, self.rx * self.phi[b][i]);
            }
        }
        for (k, h) in h_tilde.iter_mut().enumerate() {
            self.snap_matrix(h, |i, j| {
                let mut bound = 0.0;
                for a in 0..3 {
                    for b in 0..3 {
                        bound += e_skew[k][(a, b)].abs() * self.phi[a][i] * self.phi[b][j];
                    }
                }
                bound
            });
        }
        for g in gram {
            let d = g.diagonal().map(|v| v.max(0.0).sqrt());
            self.snap_matrix(g, |i, j| d[i] * d[j]);
        }
    }
}

impl Integrals {
    /// The integrals of a body of any kind.
    pub fn of_body(body: &Body) -> Integrals {
        match &body.kind {
            BodyKind::Beam(b) => Integrals::of_beam(b),
            BodyKind::Rigid(r) => Integrals::of_rigid(r),
            BodyKind::Modal(m) => Integrals::of_modal(m),
        }
    }

    /// A rigid body: `S_0 = m c`, `J_0 = I_c + m (|c|^2 I - c c^T)` (parallel axes); no elastic
    /// coordinates, every elastic matrix has 0 columns.
    pub fn of_rigid(rigid: &Rigid) -> Integrals {
        let (m, c) = (rigid.mass, rigid.center_of_mass);
        let j0 = rigid.inertia + m * (c.norm_squared() * Matrix3::identity() - c * c.transpose());
        let e3 = || DMatrix::zeros(3, 0);
        let e0 = || DMatrix::zeros(0, 0);
        Integrals {
            mass: m,
            s0: m * c,
            j0,
            n_q: 0,
            phi_bar: e3(),
            phi_tilde: e3(),
            phi_hat: [e3(), e3(), e3()],
            n: [[e0(), e0(), e0()], [e0(), e0(), e0()], [e0(), e0(), e0()]],
            m_q: e0(),
            k_q: e0(),
            first_moments: std::array::from_fn(|_| std::array::from_fn(|_| DVector::zeros(0))),
            h_tilde: [e0(), e0(), e0()],
            basis: None,
            k_g: e0(),
            c_q: e0(),
            damped: false,
            nodes: Vec::new(),
        }
    }

    /// A uniform beam (Sec. VIII, eqs. 83-86), integrated over `xi in [xi_l, xi_r]`, its
    /// round-off zeros snapped to 0.0 ([`ROUNDOFF`]).
    pub fn of_beam(beam: &Beam) -> Integrals {
        Integrals::of_beam_snapped(beam, ROUNDOFF)
    }

    /// [`Self::of_beam`] with the snapping tolerance `tol` (0.0: the raw quadrature).
    fn of_beam_snapped(beam: &Beam, tol: f64) -> Integrals {
        let basis = BeamBasis::new(beam);
        let (l, n_q, n_f) = (beam.length, basis.n_q(), basis.n_f());
        let rho_a_l = beam.density * beam.area * l; // kg per unit xi
                                                    // A `section_table`'s section relative to its mean, which the uniform fields hold
                                                    // (`(rho A, E I_y, E I_z)` factors; 1 on a uniform beam), and the rule broken at its
                                                    // rows, where the linear interpolation has its kinks.
        let section = |xi: f64| match &beam.table {
            None => (1.0, 1.0, 1.0),
            Some(t) => {
                let (m, ey, ez) = t.at(xi);
                (m / beam.density, ey / beam.iy, ez / beam.iz)
            }
        };
        let rule = match &beam.table {
            None => basis.rule(),
            Some(t) => basis.rule_with(&t.xi),
        };

        let mut xi0 = 0.0; // int dxi
        let mut xi1 = 0.0; // int xi dxi
        let mut xi2 = 0.0; // int xi^2 dxi
        let mut phi_bar = DMatrix::zeros(3, n_q);
        let mut phi_tilde = DMatrix::zeros(3, n_q);
        let mut phi_hat = [
            DMatrix::zeros(3, n_q),
            DMatrix::zeros(3, n_q),
            DMatrix::zeros(3, n_q),
        ];
        let mut n: [[DMatrix<f64>; 3]; 3] =
            std::array::from_fn(|_| std::array::from_fn(|_| DMatrix::zeros(n_q, n_q)));
        // int (E I / E I_mean) phi'' phi''^T dxi, for bending in y (E I_z) and in z (E I_y).
        let mut kpp_y = DMatrix::zeros(n_f, n_f);
        let mut kpp_z = DMatrix::zeros(n_f, n_f);
        let mut kg1 = DMatrix::zeros(n_f, n_f); // int (xi_e^2 - xi^2) phi' phi'^T dxi
                                                // r = (l xi, 0, 0): only P_xb is non-zero.
        let mut first_moments: [[DVector<f64>; 3]; 3] =
            std::array::from_fn(|_| std::array::from_fn(|_| DVector::zeros(n_q)));
        let e = [Vector3::x(), Vector3::y(), Vector3::z()];
        let e_skew = [skew(&e[0]), skew(&e[1]), skew(&e[2])];

        let mut values = basis.eval(0.0);
        let mut phi = DMatrix::zeros(3, n_q);
        rule.for_each(|xi, w_xi| {
            let (fm, fy, fz) = section(xi);
            // The mass weight of the point; `w_xi` alone weighs the stiffness.
            let w = w_xi * fm;
            xi0 += w;
            xi1 += w * xi;
            xi2 += w * xi * xi;
            basis.phi_inplace(xi, &mut values, &mut phi);
            let r_skew = skew(&Vector3::new(l * xi, 0.0, 0.0));
            phi_bar += &phi * w;
            phi_tilde.gemm(w, &r_skew, &phi, 1.0);
            for k in 0..3 {
                phi_hat[k].gemm(w, &(r_skew * e_skew[k]), &phi, 1.0);
            }
            let rows = [
                phi.row(0).transpose(),
                phi.row(1).transpose(),
                phi.row(2).transpose(),
            ];
            for (p_xb, row_b) in first_moments[0].iter_mut().zip(&rows) {
                p_xb.axpy(w * l * xi, row_b, 1.0);
            }
            for (n_a, row_a) in n.iter_mut().zip(&rows) {
                for (n_ab, row_b) in n_a.iter_mut().zip(&rows) {
                    n_ab.ger(w, row_a, row_b, 1.0);
                }
            }
            let d2 = nalgebra::DVectorView::from_slice(&values.d2, n_f);
            kpp_y.ger(w_xi * fz, &d2, &d2, 1.0);
            kpp_z.ger(w_xi * fy, &d2, &d2, 1.0);
            let xe = if xi >= 0.0 { beam.xi[1] } else { beam.xi[0] };
            let d1 = nalgebra::DVectorView::from_slice(&values.d1, n_f);
            // The axial force's profile: (xi_e^2 - xi^2) rho A / 2 on a uniform beam,
            // int_xi^xi_e rho A(s) s ds on a tabulated one (relative to the mean rho A).
            let tension = match &beam.table {
                None => xe * xe - xi * xi,
                Some(t) => 2.0 * (t.mass_moment(xe) - t.mass_moment(xi)) / beam.density,
            };
            kg1.ger(w_xi * tension, &d1, &d1, 1.0);
        });

        let scale = |m: &mut DMatrix<f64>| *m *= rho_a_l;
        scale(&mut phi_bar);
        scale(&mut phi_tilde);
        phi_hat.iter_mut().for_each(scale);
        n.iter_mut().flatten().for_each(scale);
        first_moments
            .iter_mut()
            .flatten()
            .for_each(|v| *v *= rho_a_l);

        let mut k_q = DMatrix::zeros(n_q, n_q);
        let mut k_g = DMatrix::zeros(n_q, n_q);
        for d in 0..beam.bending.len() {
            k_g.view_mut((d * n_f, d * n_f), (n_f, n_f))
                .copy_from(&(&kg1 * (0.5 * rho_a_l)));
        }
        for (d, dir) in beam.bending.iter().enumerate() {
            let (ei, kpp) = match dir {
                BendDir::Y => (beam.youngs_modulus * beam.iz, &kpp_y),
                BendDir::Z => (beam.youngs_modulus * beam.iy, &kpp_z),
            };
            k_q.view_mut((d * n_f, d * n_f), (n_f, n_f))
                .copy_from(&(kpp * (ei / l.powi(3))));
        }

        // H-tilde_k = sum_ab (e_k~)_ab N_ab: Phi^T e_k~ Phi = sum_ab phi_a (e_k~)_ab phi_b^T.
        let mut h_tilde: [DMatrix<f64>; 3] = std::array::from_fn(|k| {
            let mut h = DMatrix::zeros(n_q, n_q);
            for a in 0..3 {
                for b in 0..3 {
                    let c = e_skew[k][(a, b)];
                    if c != 0.0 {
                        h += &n[a][b] * c;
                    }
                }
            }
            h
        });

        // The sections' rotary inertia, rho l diag(Iy + Iz, Iy, Iz) (eq. 83); a table's mean
        // rho I over the beam (exact for the linear interpolation).
        let (rho_iy, rho_iz) = match &beam.table {
            None => (beam.density * beam.iy, beam.density * beam.iz),
            Some(t) => (t.mean(&t.rho_iy), t.mean(&t.rho_iz)),
        };
        let rotary = l * Matrix3::from_diagonal(&Vector3::new(rho_iy + rho_iz, rho_iy, rho_iz));
        let line = rho_a_l * l * l * xi2 * Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0));
        let mut s0 = Vector3::new(rho_a_l * l * xi1, 0.0, 0.0);
        Roundoff::new(tol, rho_a_l * xi0, rho_a_l * l * l * xi2, &n).snap(
            &mut s0,
            &mut phi_bar,
            &mut phi_tilde,
            &mut phi_hat,
            &mut n,
            &mut first_moments,
            &mut h_tilde,
            [&mut k_q, &mut k_g],
        );
        let m_q = &n[0][0] + &n[1][1] + &n[2][2];
        // Per bending direction (M_s and K_s are block-diagonal over them), so that a pair of
        // equal frequencies in y and z keeps each its own ratio and no coupling.
        let mut c_q = DMatrix::zeros(n_q, n_q);
        if !beam.damping_ratio.is_empty() {
            for d in 0..beam.bending.len() {
                let r = d * n_f;
                let block = |m: &DMatrix<f64>| m.view((r, r), (n_f, n_f)).into_owned();
                let zeta = &beam.damping_ratio[r..r + n_f];
                c_q.view_mut((r, r), (n_f, n_f)).copy_from(&modal_damping(
                    &block(&m_q),
                    &block(&k_q),
                    zeta,
                ));
            }
        }
        Integrals {
            mass: rho_a_l * xi0,
            s0,
            j0: rotary + line,
            n_q,
            phi_bar,
            phi_tilde,
            phi_hat,
            n,
            m_q,
            k_q,
            first_moments,
            h_tilde,
            basis: Some(basis),
            k_g,
            damped: c_q.iter().any(|&v| v != 0.0),
            c_q,
            nodes: Vec::new(),
        }
    }

    /// A modal body (finite-element data, [`Modal`]): the integrals of eqs. (5a), (14), (16) as
    /// sums over its lumped nodes (point masses at `r_n`), with `Phi_n` (`Psi_n`) the nodal
    /// translations (rotations) of the modes kept. A node's own rotary inertia `J_n` enters
    /// `J_s0` only, as a beam's section inertia does: every elastic integral is the point
    /// masses', so that (18) stays the kinetic energy's equations (a rotary part in `M_s` or
    /// `Phi-tilde` would reach their velocity terms, which take `M_s = sum N_aa`).
    /// `K_s = diag(omega_k^2 mu_k)` and `C_s = diag(2 zeta_k omega_k mu_k)` with the modal masses
    /// `mu_k = sum m_n |Phi_n e_k|^2` of the same point masses; no geometric stiffness.
    pub fn of_modal(modal: &Modal) -> Integrals {
        let k = modal.n_q();
        let e_skew = [Vector3::x(), Vector3::y(), Vector3::z()].map(|e| skew(&e));
        let mut ig = Integrals {
            mass: 0.0,
            s0: Vector3::zeros(),
            j0: Matrix3::zeros(),
            n_q: k,
            phi_bar: DMatrix::zeros(3, k),
            phi_tilde: DMatrix::zeros(3, k),
            phi_hat: std::array::from_fn(|_| DMatrix::zeros(3, k)),
            n: std::array::from_fn(|_| std::array::from_fn(|_| DMatrix::zeros(k, k))),
            m_q: DMatrix::zeros(k, k),
            k_q: DMatrix::zeros(k, k),
            first_moments: std::array::from_fn(|_| std::array::from_fn(|_| DVector::zeros(k))),
            h_tilde: std::array::from_fn(|_| DMatrix::zeros(k, k)),
            basis: None,
            k_g: DMatrix::zeros(k, k),
            c_q: DMatrix::zeros(k, k),
            damped: false,
            nodes: Vec::with_capacity(modal.nodes.len()),
        };
        for (i, node) in modal.nodes.iter().enumerate() {
            let (m, r, jn) = (node.mass, node.position, node.inertia);
            let phi = DMatrix::from_fn(3, k, |a, c| modal.modes[c].translation[i][a]);
            let psi = DMatrix::from_fn(3, k, |a, c| modal.modes[c].rotation[i][a]);
            let rs = DMatrix::from_column_slice(3, 3, skew(&r).as_slice());
            ig.mass += m;
            ig.s0 += r * m;
            ig.j0 += (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m + jn;
            ig.phi_bar += &phi * m;
            ig.phi_tilde += &rs * &phi * m;
            for (ph, es) in ig.phi_hat.iter_mut().zip(&e_skew) {
                let res = DMatrix::from_column_slice(3, 3, (skew(&r) * es).as_slice());
                *ph += &res * &phi * m;
            }
            for a in 0..3 {
                let row_a = phi.row(a).transpose();
                for b in 0..3 {
                    let row_b = phi.row(b).transpose();
                    ig.n[a][b] += &row_a * row_b.transpose() * m;
                    ig.first_moments[a][b] += &row_b * (m * r[a]);
                }
            }
            ig.nodes.push((r, phi, psi));
        }
        ig.m_q = &ig.n[0][0] + &ig.n[1][1] + &ig.n[2][2];
        for kk in 0..3 {
            for a in 0..3 {
                for b in 0..3 {
                    let c = e_skew[kk][(a, b)];
                    if c != 0.0 {
                        ig.h_tilde[kk] += &ig.n[a][b] * c;
                    }
                }
            }
        }
        for (c, mode) in modal.modes.iter().enumerate() {
            let mu = ig.m_q[(c, c)];
            ig.k_q[(c, c)] = mode.frequency * mode.frequency * mu;
            ig.c_q[(c, c)] = 2.0 * mode.damping * mode.frequency * mu;
        }
        ig.damped = ig.c_q.iter().any(|&v| v != 0.0);
        ig
    }

    /// `Phi` and `Psi` (3 x n_q) at the node of a modal body at `point` (body axes); `None` for
    /// another point or another kind of body.
    pub fn at_node(&self, point: &Vector3<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        (self.nodes.iter())
            .find(|(p, _, _)| p == point)
            .map(|(_, phi, psi)| (phi.clone(), psi.clone()))
    }
}

/// The clamped modes of `K v = omega^2 M v`: `L` of `M = L L^T` and the eigenpairs
/// `(omega^2, u)` of the symmetric `L^-1 K L^-T`, ascending (the modes are `v = L^-T u`, scaled
/// to `V^T M V = I`). `None` where `M` is not positive definite (dependent functions).
fn clamped_modes(
    m_q: &DMatrix<f64>,
    k_q: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, Vec<(f64, DVector<f64>)>)> {
    let l = m_q.clone().cholesky()?.l();
    let l_inv = l.clone().try_inverse()?;
    let s = &l_inv * k_q * l_inv.transpose();
    let eig = ((&s + s.transpose()) * 0.5).symmetric_eigen();
    let mut pairs: Vec<(f64, DVector<f64>)> = (0..eig.eigenvalues.len())
        .map(|k| (eig.eigenvalues[k], eig.eigenvectors.column(k).into_owned()))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    Some((l, pairs))
}

/// [`Integrals::c_q`] of the ratios `zeta` (one per mode, ascending; empty: undamped, the zero
/// matrix). With `V = L^-T U`, `M V = L U`, so `C = L U diag(2 zeta omega) U^T L^T`.
fn modal_damping(m_q: &DMatrix<f64>, k_q: &DMatrix<f64>, zeta: &[f64]) -> DMatrix<f64> {
    let n = m_q.nrows();
    let mut c = DMatrix::zeros(n, n);
    if zeta.is_empty() {
        return c;
    }
    // The validator has checked the mass matrix's functions; dependent ones leave it undamped.
    let Some((l, modes)) = clamped_modes(m_q, k_q) else {
        return c;
    };
    for ((w2, u), z) in modes.iter().zip(zeta) {
        let mu = &l * u;
        c += &mu * mu.transpose() * (2.0 * z * w2.max(0.0).sqrt());
    }
    // Couplings that vanish exactly (between functions the integrals decouple) come out of the
    // eigenvectors as round-off: snapped to 0 as the other integrals are, so that they stay
    // structural zeros of the generated code.
    let size = c.amax();
    c.apply(|v| {
        if v.abs() <= ROUNDOFF * size {
            *v = 0.0
        }
    });
    (&c + c.transpose()) * 0.5
}

impl<N: Scalar> Integrals<N> {
    /// `Phi-hat(omega) = int rho r~ omega~ Phi dD` (kg m / s), dim 3 x n_q, eq. (14).
    pub fn phi_hat<T: Lift<N>>(&self, omega: &Vector3<T>) -> DMatrix<T> {
        T::scaled_n(&self.phi_hat[0], omega.x)
            + T::scaled_n(&self.phi_hat[1], omega.y)
            + T::scaled_n(&self.phi_hat[2], omega.z)
    }

    /// `H-tilde(omega) = int rho Phi^T omega~ Phi dD` (kg / s), dim n_q x n_q, skew-symmetric,
    /// eq. (14).
    pub fn h_tilde<T: Lift<N>>(&self, omega: &Vector3<T>) -> DMatrix<T> {
        T::scaled_n(&self.h_tilde[0], omega.x)
            + T::scaled_n(&self.h_tilde[1], omega.y)
            + T::scaled_n(&self.h_tilde[2], omega.z)
    }

    /// `H-bar(omega) = int rho Phi^T omega~^2 Phi dD = sum_ab omega_a omega_b N_ab - |omega|^2 M_s`
    /// (kg / s^2), dim n_q x n_q, symmetric, eq. (14).
    pub fn h_bar<T: Lift<N>>(&self, omega: &Vector3<T>) -> DMatrix<T> {
        let mut h = T::scaled_n(&self.m_q, -omega.norm_squared());
        for a in 0..3 {
            for b in 0..3 {
                let c = omega[a] * omega[b];
                // NOTE: a dual number compares by its value; its derivative may be nonzero.
                if T::DUAL || c != T::zero() {
                    h += T::scaled_n(&self.n[a][b], c);
                }
            }
        }
        h
    }

    /// The geometric stiffness `K_g(omega) = (omega_y^2 + omega_z^2) k_g` (N/m), see [`Self::k_g`].
    pub fn k_geometric<T: Lift<N>>(&self, omega: &Vector3<T>) -> DMatrix<T> {
        T::scaled_n(&self.k_g, omega.y * omega.y + omega.z * omega.z)
    }

    /// The same integrals with every number mapped by `f`, in one fixed order (the order of
    /// [`Integrals::number_names`]): `mass`, `s0`, `j0`, `phi_bar`, `phi_tilde`, `phi_hat`,
    /// `n`, `m_q`, `k_q`, `first_moments`, `h_tilde`, `k_g`, `c_q`, each matrix column-major.
    pub fn map_numbers<M: Scalar>(&self, f: &mut impl FnMut(N) -> M) -> Integrals<M> {
        let mass = f(self.mass);
        let s0 = self.s0.map(&mut *f);
        let j0 = self.j0.map(&mut *f);
        let phi_bar = self.phi_bar.map(&mut *f);
        let phi_tilde = self.phi_tilde.map(&mut *f);
        let phi_hat = [0, 1, 2].map(|k| self.phi_hat[k].map(&mut *f));
        let n = [0, 1, 2].map(|a| [0, 1, 2].map(|b| self.n[a][b].map(&mut *f)));
        let m_q = self.m_q.map(&mut *f);
        let k_q = self.k_q.map(&mut *f);
        let first_moments =
            [0, 1, 2].map(|a| [0, 1, 2].map(|b| self.first_moments[a][b].map(&mut *f)));
        let h_tilde = [0, 1, 2].map(|k| self.h_tilde[k].map(&mut *f));
        let k_g = self.k_g.map(&mut *f);
        let c_q = self.c_q.map(&mut *f);
        Integrals {
            mass,
            s0,
            j0,
            n_q: self.n_q,
            phi_bar,
            phi_tilde,
            phi_hat,
            n,
            m_q,
            k_q,
            first_moments,
            h_tilde,
            basis: self.basis.clone(),
            k_g,
            c_q,
            damped: self.damped,
            nodes: self.nodes.clone(),
        }
    }

    /// The name of each number of [`Self::map_numbers`], in its order, after `body`:
    /// `<body>.mass`, `<body>.S0.x`, `<body>.J0.xy`, `<body>.phi_bar[r,c]`, ...
    pub fn number_names(&self, body: &str) -> Vec<String> {
        const XYZ: [&str; 3] = ["x", "y", "z"];
        let mut names = vec![format!("{body}.mass")];
        names.extend(XYZ.map(|a| format!("{body}.S0.{a}")));
        for c in XYZ {
            names.extend(XYZ.map(|r| format!("{body}.J0.{r}{c}")));
        }
        // Column-major, as nalgebra maps a matrix.
        let mut matrix = |what: String, m: &DMatrix<N>| {
            for c in 0..m.ncols() {
                names.extend((0..m.nrows()).map(|r| format!("{body}.{what}[{r},{c}]")));
            }
        };
        matrix("phi_bar".into(), &self.phi_bar);
        matrix("phi_tilde".into(), &self.phi_tilde);
        for (k, m) in XYZ.iter().zip(&self.phi_hat) {
            matrix(format!("phi_hat_{k}"), m);
        }
        for (a, row) in XYZ.iter().zip(&self.n) {
            for (b, m) in XYZ.iter().zip(row) {
                matrix(format!("N_{a}{b}"), m);
            }
        }
        matrix("M".into(), &self.m_q);
        matrix("K".into(), &self.k_q);
        for (a, row) in XYZ.iter().zip(&self.first_moments) {
            for (b, v) in XYZ.iter().zip(row) {
                let m = DMatrix::from_column_slice(v.len(), 1, v.as_slice());
                matrix(format!("P_{a}{b}"), &m);
            }
        }
        for (k, m) in XYZ.iter().zip(&self.h_tilde) {
            matrix(format!("H_tilde_{k}"), m);
        }
        matrix("k_g".into(), &self.k_g);
        matrix("C".into(), &self.c_q);
        names
    }
}

impl Integrals {
    /// The frozen-rate effective stiffness of the elastic equations at body rate `omega`:
    /// `K_s + H-bar(omega)` (the centrifugal softening of eq. 18), plus `K_g(omega)` when the
    /// geometric stiffening is on. The elastic motion about a steady spin is unstable when it is
    /// not positive definite.
    pub fn k_effective(&self, omega: &Vector3<f64>, stiffening: bool) -> DMatrix<f64> {
        let mut k = &self.k_q + self.h_bar(omega);
        if stiffening {
            k += self.k_geometric(omega);
        }
        k
    }

    /// The natural circular frequencies (rad/s, ascending) of the body's elastic coordinates
    /// clamped at its origin: the Ritz values `omega^2` of `K_s v = omega^2 M_s v` (eqs. 86a-b),
    /// upper bounds of the beam's clamped frequencies that equal them where the functions are
    /// its eigenfunctions. Empty for a rigid body, and where `M_s` is not positive definite
    /// (dependent functions).
    pub fn natural_frequencies(&self) -> Vec<f64> {
        if self.n_q == 0 {
            return Vec::new();
        }
        match clamped_modes(&self.m_q, &self.k_q) {
            Some((_, modes)) => modes.iter().map(|(w2, _)| w2.max(0.0).sqrt()).collect(),
            None => Vec::new(),
        }
    }

    /// `Phi(xi)` (eq. 12), dim 3 x n_q; 3 x 0 for a rigid body.
    pub fn phi_at(&self, xi: f64) -> DMatrix<f64> {
        match &self.basis {
            Some(b) => b.phi(xi),
            None => DMatrix::zeros(3, 0),
        }
    }

    /// `Psi(xi)` (eq. 22), dim 3 x n_q; 3 x 0 for a rigid body.
    pub fn psi_at(&self, xi: f64) -> DMatrix<f64> {
        match &self.basis {
            Some(b) => b.psi(xi),
            None => DMatrix::zeros(3, 0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    /// A clamped-free aluminium beam (l = 10 m, d = 32 mm) with the functions `shapes`, and
    /// its frequency scale `sqrt(E I / (rho A l^4))` (rad/s).
    fn cantilever(shapes: &str, bending: &str) -> (Integrals, f64) {
        let text = format!(
            "name = \"c\"\n[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\nname = \"arm\"\nkind = \"beam\"\nfixed = true\n\
             length = 10.0\ndiameter = 0.032\ndensity = 2700.0\nyoungs_modulus = 70e9\n\
             xi = [0.0, 1.0]\nbending = {bending}\nshape_functions = {shapes}\n"
        );
        let model = Model::from_str(&text, "c.toml").unwrap();
        let BodyKind::Beam(b) = &model.bodies[0].kind else {
            unreachable!()
        };
        let scale = (b.youngs_modulus * b.iz / (b.density * b.area * b.length.powi(4))).sqrt();
        (Integrals::of_body(&model.bodies[0]), scale)
    }

    /// With the beam's own eigenfunctions the Ritz values are its clamped-free frequencies
    /// `(beta_n l)^2 sqrt(E I / (rho A l^4))`, `beta_n l` the roots of `cos cosh = -1` as the
    /// tables give them (Blevins, Formulas for Natural Frequency and Mode Shape, table 8-1).
    #[test]
    fn the_ritz_frequencies_of_a_cantilever_are_its_closed_form_ones() {
        const BETA_L: [f64; 4] = [1.875_104_07, 4.694_091_13, 7.854_757_44, 10.995_540_73];
        let (ig, scale) = cantilever("[\"CF1\", \"CF2\", \"CF3\", \"CF4\"]", "[\"y\", \"z\"]");
        let w = ig.natural_frequencies();
        assert_eq!(w.len(), 8);
        for (n, beta) in BETA_L.iter().enumerate() {
            let exact = beta * beta * scale;
            // Each frequency twice: the two bending directions of the round section.
            for k in [2 * n, 2 * n + 1] {
                let rel = (w[k] - exact).abs() / exact;
                assert!(
                    rel < 1e-7,
                    "mode {}: {} vs {exact} rad/s ({rel:e})",
                    n + 1,
                    w[k]
                );
            }
        }
        // Other admissible functions bound them from above (Rayleigh-Ritz).
        let (ig, scale) = cantilever("[\"CP1\", \"CP2\", \"CP3\"]", "[\"y\"]");
        let w = ig.natural_frequencies();
        for (n, beta) in BETA_L.iter().take(3).enumerate() {
            assert!(w[n] > beta * beta * scale * (1.0 + 1e-6), "{} rad/s", w[n]);
        }
        assert!(Integrals::of_rigid(&crate::model::Rigid {
            mass: 1.0,
            center_of_mass: Vector3::zeros(),
            inertia: Matrix3::identity(),
        })
        .natural_frequencies()
        .is_empty());
    }

    /// Every beam of every shipped model.
    fn shipped_beams() -> Vec<(String, Beam)> {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
        let mut files = Vec::new();
        for dir in [root.to_string(), format!("{root}/control")] {
            for e in std::fs::read_dir(&dir).unwrap() {
                let p = e.unwrap().path();
                if p.extension().is_some_and(|x| x == "toml") {
                    files.push(p);
                }
            }
        }
        files.sort();
        let mut beams = Vec::new();
        for path in &files {
            let text = std::fs::read_to_string(path).unwrap();
            let model = Model::from_str(&text, path.display().to_string()).unwrap();
            for body in &model.bodies {
                if let BodyKind::Beam(beam) = &body.kind {
                    beams.push((format!("{}: {}", path.display(), body.name), beam.clone()));
                }
            }
        }
        beams
    }

    /// Every matrix of the integrals, flattened, in a fixed order.
    fn entries(i: &Integrals) -> Vec<f64> {
        let mut v: Vec<f64> = i.s0.iter().copied().collect();
        let mut push = |m: &[f64]| v.extend_from_slice(m);
        push(i.phi_bar.as_slice());
        push(i.phi_tilde.as_slice());
        push(i.m_q.as_slice());
        push(i.k_q.as_slice());
        push(i.k_g.as_slice());
        for k in 0..3 {
            push(i.phi_hat[k].as_slice());
            push(i.h_tilde[k].as_slice());
            push(i.first_moments[0][k].as_slice());
            for b in 0..3 {
                push(i.n[k][b].as_slice());
            }
        }
        v
    }

    /// The snapping removes round-off only. Over every beam of every shipped model the entries
    /// it zeroes are the same at a tolerance of 1e-14 and of 1e-6 of their bound (so the zeros it
    /// finds are far below 1e-14 and every true integral far above 1e-6: [`ROUNDOFF`] = 1e-12
    /// sits in an empty gap of eight decades), and every entry it keeps is the raw quadrature's.
    #[test]
    fn integrals_snap_only_round_off() {
        let (mut snapped, mut total) = (0, 0);
        for (name, beam) in shipped_beams() {
            let raw = entries(&Integrals::of_beam_snapped(&beam, 0.0));
            let tight = entries(&Integrals::of_beam_snapped(&beam, 1e-14));
            let loose = entries(&Integrals::of_beam_snapped(&beam, 1e-6));
            let used = entries(&Integrals::of_beam(&beam));
            assert_eq!(
                tight, loose,
                "{name}: the snapped set depends on the tolerance"
            );
            assert_eq!(used, loose, "{name}");
            for (r, u) in raw.iter().zip(&used) {
                total += 1;
                if *u == 0.0 && *r != 0.0 {
                    snapped += 1;
                } else {
                    // m_q sums snapped N_aa: a kept entry may lose a round-off part only.
                    assert!(
                        (u - r).abs() <= 1e-15 * r.abs().max(1e-300),
                        "{name}: {r} -> {u}"
                    );
                }
            }
        }
        println!("{snapped} of {total} integral entries snapped to zero");
        assert!(snapped > 0);
    }

    /// Closed forms of the zeros: the centre beam of the three-beam example (`xi` in
    /// [-0.5, 0.5]) has no first moment about its middle, and the clamped-free eigenfunctions of
    /// beams 2 and 3 are orthogonal in mass and stiffness (diagonal `M_s`, `K_s`).
    #[test]
    fn known_zeros_of_the_three_beam_example_are_exact() {
        let beams = shipped_beams();
        let find = |suffix: &str| {
            beams
                .iter()
                .find(|(n, _)| n.ends_with(suffix))
                .map(|(_, b)| Integrals::of_beam(b))
                .unwrap()
        };
        let centre = find("models/three_beam.toml: beam1");
        assert_eq!(centre.s0, Vector3::zeros());
        assert!(centre.mass > 0.0);
        let outer = find("models/three_beam.toml: beam2");
        for m in [&outer.m_q, &outer.k_q] {
            for i in 0..m.nrows() {
                assert!(m[(i, i)] > 0.0);
                for j in 0..m.ncols() {
                    if i != j {
                        assert_eq!(m[(i, j)], 0.0, "{m}");
                    }
                }
            }
        }
    }
}
