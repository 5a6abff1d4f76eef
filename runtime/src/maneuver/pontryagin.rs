//! Pontryagin's conditions along a designed maneuver: the costates integrated backward (the
//! adjoint `lambda_dot = -(df/dx)^T lambda` of the zero-order equations, eq. 57), the
//! multipliers of the end conditions, the switching function `S = lambda^T b`, its sign
//! changes against the switches, and how constant the Hamiltonian is.

use super::shooting::{Profiled, Shooter};
use super::singular_arc::{arc_check, ArcCheck, SingularDesign};
use super::ManeuverDesign;
use crate::dynamics::{Dynamics, DynamicsError};
use crate::integrate::{integrate, IntegratorKind, Settings};
use crate::model::{Interpolation, Profile};
use nalgebra::DMatrix;

/// The adjoint of the zero-order system run backward: state `[x, Lambda]` in `tau = T - t`,
/// `dx/dtau = -f`, `dLambda/dtau = (df/dx)^T Lambda` (Jacobian by central differences).
struct Adjoint {
    sys: Box<dyn Profiled>,
    t_final: f64,
    n: usize,
    m: usize,
    f: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
    xp: Vec<f64>,
    jac: DMatrix<f64>,
}

impl Adjoint {
    fn jacobian(&mut self, t: f64, x: &[f64]) -> Result<(), DynamicsError> {
        for j in 0..self.n {
            let h = 1e-7 * (1.0 + x[j].abs());
            self.xp.copy_from_slice(x);
            self.xp[j] = x[j] + h;
            self.sys.rhs(t, &self.xp, &mut self.fp)?;
            self.xp[j] = x[j] - h;
            self.sys.rhs(t, &self.xp, &mut self.fm)?;
            for i in 0..self.n {
                self.jac[(i, j)] = (self.fp[i] - self.fm[i]) / (2.0 * h);
            }
        }
        Ok(())
    }
}

impl Dynamics for Adjoint {
    fn dim(&self) -> usize {
        self.n * (1 + self.m)
    }
    fn rhs(&mut self, tau: f64, z: &[f64], dz: &mut [f64]) -> Result<(), DynamicsError> {
        let t = self.t_final - tau;
        let n = self.n;
        let x = &z[..n];
        self.sys.rhs(t, x, &mut self.f)?;
        self.jacobian(t, x)?;
        for (d, f) in dz[..n].iter_mut().zip(&self.f) {
            *d = -f;
        }
        for c in 0..self.m {
            let lam = &z[n * (1 + c)..n * (2 + c)];
            for j in 0..n {
                dz[n * (1 + c) + j] = self.jac.column(j).dot(&nalgebra::DVectorView::from(lam));
            }
        }
        Ok(())
    }
    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.sys
            .begin_segment(self.t_final - t_end, self.t_final - t_start);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.sys
            .breakpoints()
            .into_iter()
            .map(|b| self.t_final - b)
            .collect()
    }
}

/// Pontryagin's conditions along a designed maneuver.
#[derive(Debug, Clone)]
pub struct PmpCheck {
    /// Grid times (s), increasing, the switch times among them.
    pub t: Vec<f64>,
    /// Number of switches of the checked profile.
    pub switches_checked: usize,
    /// Switching function `S = lambda^T b` on the grid, `lambda` normalised so that `H = -1`.
    pub s: Vec<f64>,
    /// Hamiltonian part `lambda^T (f + b u)` on the grid.
    pub h: Vec<f64>,
    /// Singular values of the switching functions of the end conditions (how many independent
    /// conditions the torque sees).
    pub singular_values: Vec<f64>,
    pub rank: usize,
    /// Where `S` changes sign (linear interpolation on the grid).
    pub sign_changes: Vec<f64>,
    /// Largest distance of a designed switch from the nearest sign change (s); infinite if a
    /// switch has none.
    pub switch_offset: f64,
    /// Sign changes farther than 1 % of `T` from every switch.
    pub extra_sign_changes: usize,
    /// Grid points (off the switches) where `u S > 0`, against `u = -M sign S`.
    pub wrong_sign: usize,
    /// Largest `|H - mean H| / |mean H|` over the grid.
    pub h_spread: f64,
    /// Mean of `lambda^T (f + b u)` before normalisation, relative to its size (abnormal if ~0).
    pub h_raw: f64,
    /// Smallest `|S| / max |S|` on the grid farther than 2 % of `T` from every switch.
    pub margin: f64,
    /// The multipliers `nu` of the end conditions (in `Shooter::conditions` order, scaled as
    /// `S`): transversality, `lambda(T) = sum nu_i grad g_i`, the coordinates without a target
    /// (the outer beams' angles, `R_1`, `V_1`) with `lambda = 0` at `T`.
    pub nu: Vec<f64>,
    /// The first and last grid times where `u S > 0` (the wrong sign), if any.
    pub wrong_window: Option<(f64, f64)>,
    /// Largest `|S| / max |S|` where the sign is wrong: small when `S` only hovers about zero
    /// there, as it does where the optimum has a singular arc.
    pub wrong_peak: f64,
    /// The free arc of a bang-singular-bang design ([`pmp_check_singular`]).
    pub arc: Option<ArcCheck>,
}

/// `|S| / max |S|` allowed on a free arc for [`PmpCheck::holds`]: the torque there is piecewise
/// constant on cells set from the closed-form singular control, and `S` on the arc is at the
/// noise of the costates' finite differences (measured
/// 1.3e-5, 1.2e-5 and 4.9e-6 with 5, 10 and 20 cells on the three-beam maneuver, README
/// "Maneuver design"; the 4-switch bang-bang's S hovers at 2.9e-3).
pub const ARC_S_TOL: f64 = 1e-3;

impl PmpCheck {
    /// Whether the conditions hold: sign changes at the switches only (as many as there are
    /// switches, each within `tol` s of one), the sign of `u` right everywhere, `H` constant to
    /// `h_tol`; on a free arc (if any) `|S| <= ARC_S_TOL max |S|`, `|u| < M` and the generalized
    /// Legendre-Clebsch condition.
    pub fn holds(&self, tol: f64, h_tol: f64) -> bool {
        self.switch_offset <= tol
            && self.extra_sign_changes == 0
            && self.sign_changes.len() == self.switches_checked
            && self.wrong_sign == 0
            && self.h_spread <= h_tol
            && self
                .arc
                .as_ref()
                .is_none_or(|a| a.s_peak <= ARC_S_TOL && a.u_peak < 1.0 && a.glc.0 >= 0.0)
    }
}

/// Integrates the costates along `design` and checks Pontryagin's conditions on `n_grid` points.
pub fn pmp_check(
    shooter: &Shooter,
    design: &ManeuverDesign,
    n_grid: usize,
) -> Result<PmpCheck, String> {
    check_profile(
        shooter,
        &design.profile(),
        design.t_final,
        &design.switches,
        None,
        n_grid,
    )
}

/// [`pmp_check`] of a bang-singular-bang design: the bang arcs as there, and on the free arc
/// `S = 0`, `|u| < M`, the closed-form singular control and the generalized Legendre-Clebsch
/// condition ([`ArcCheck`]).
pub fn pmp_check_singular(
    shooter: &Shooter,
    design: &SingularDesign,
    n_grid: usize,
) -> Result<PmpCheck, String> {
    check_profile(
        shooter,
        &design.profile(),
        design.t_final,
        &design.switches(),
        Some(design),
        n_grid,
    )
}

fn check_profile(
    shooter: &Shooter,
    profile: &Profile,
    t_f: f64,
    switches: &[f64],
    arc: Option<&SingularDesign>,
    n_grid: usize,
) -> Result<PmpCheck, String> {
    let profile = profile.clone();
    let on_arc = |t: f64| arc.is_some_and(|a| t >= a.t_a && t <= a.t_b);
    // Switches and junctions: where `S` may vanish on a bang arc's edge.
    let corners: Vec<f64> = switches
        .iter()
        .copied()
        .chain(arc.iter().flat_map(|a| [a.t_a, a.t_b]))
        .collect();
    let sys = shooter.system(&profile);
    let n = sys.dim();
    let m = shooter.conditions.len();
    // The state at T, then [x(T), e_{c_1}, .., e_{c_m}].
    let mut sh = shooter.clone();
    let x_t = sh.end_state(&profile, t_f)?;
    let mut z0 = vec![0.0; n * (1 + m)];
    z0[..n].copy_from_slice(x_t.as_slice());
    for (c, &(i, _)) in shooter.conditions.iter().enumerate() {
        z0[n * (1 + c) + i] = 1.0;
    }
    let mut grid: Vec<f64> = (0..n_grid)
        .map(|i| t_f * i as f64 / (n_grid - 1) as f64)
        .chain(corners.iter().copied())
        // On a free arc, three points a cell (at 1/6, 1/2, 5/6 of it) for its means.
        .chain(arc.iter().flat_map(|a| {
            let (k, h) = (a.values.len(), (a.t_b - a.t_a) / a.values.len() as f64);
            (0..3 * k).map(move |i| a.t_a + h * (i as f64 + 0.5) / 3.0)
        }))
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|a, b| (*a - *b).abs() < 1e-12 * t_f);
    let taus: Vec<f64> = grid.iter().rev().map(|t| t_f - t).collect();
    let mut adj = Adjoint {
        sys,
        t_final: t_f,
        n,
        m,
        f: vec![0.0; n],
        fp: vec![0.0; n],
        fm: vec![0.0; n],
        xp: vec![0.0; n],
        jac: DMatrix::zeros(n, n),
    };
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(taus.len());
    // NOTE: fixed-step RK4, not an adaptive method: the finite-difference Jacobian carries
    // rounding noise (~1e-9 relative) that an error controller would chase with ever smaller
    // steps. 8 steps per output interval of T / (n_grid - 1).
    let settings = Settings::new(
        IntegratorKind::Rk4,
        1e-9,
        1e-11,
        t_f / (8 * (n_grid - 1)) as f64,
    );
    integrate(&mut adj, &z0, &taus, &settings, &mut |_, z| {
        out.push(z.to_vec());
        Ok(())
    })
    .map_err(|e| format!("costate integration: {e}"))?;
    out.reverse();
    // b(x) = f(x, u = 1) - f(x, u = 0) (u enters linearly), and f(x, u(t)).
    let constant = |u: f64| Profile::Table {
        t: vec![0.0, 2.0 * t_f + 1.0],
        value: vec![u, u],
        interpolation: Interpolation::Hold,
    };
    let mut one = shooter.system(&constant(1.0));
    let mut zero = shooter.system(&constant(0.0));
    let mut actual = shooter.system(&profile);
    let (mut f1, mut f0, mut fu) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let ng = grid.len();
    let mut smat = DMatrix::zeros(ng, m);
    let mut hmat = DMatrix::zeros(ng, m);
    let mut u = vec![0.0; ng];
    for (g, (&t, z)) in grid.iter().zip(&out).enumerate() {
        let x = &z[..n];
        for sys in [&mut one, &mut zero, &mut actual] {
            sys.begin_segment(t, t);
        }
        let e = |e: DynamicsError| e.to_string();
        one.rhs(t, x, &mut f1).map_err(e)?;
        zero.rhs(t, x, &mut f0).map_err(e)?;
        actual.rhs(t, x, &mut fu).map_err(e)?;
        u[g] = profile.value(t);
        for c in 0..m {
            let lam = &z[n * (1 + c)..n * (2 + c)];
            smat[(g, c)] = (0..n).map(|i| lam[i] * (f1[i] - f0[i])).sum::<f64>();
            hmat[(g, c)] = (0..n).map(|i| lam[i] * fu[i]).sum::<f64>();
        }
    }
    // The independent switching functions: the end conditions the torque can move.
    let svd = smat.clone().svd(false, true);
    let sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    let vt = svd.v_t.ok_or("SVD failed")?;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    let basis: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&i| sv[i] > 1e-6 * smax)
        .collect();
    let rank = basis.len();
    let vr = DMatrix::from_fn(m, rank, |i, j| vt[(basis[j], i)]);
    // Multipliers: S(t_j) = 0 at every switch, the least-squares null vector.
    let at: Vec<usize> = switches
        .iter()
        .map(|s| {
            grid.iter()
                .position(|t| (t - s).abs() < 1e-12 * t_f)
                .unwrap_or(0)
        })
        .collect();
    let psi = &smat * &vr;
    let gm = DMatrix::from_fn(at.len(), rank, |i, j| psi[(at[i], j)] / smax);
    let eig = (gm.transpose() * &gm).symmetric_eigen();
    let kmin = (0..rank)
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        .ok_or("no switching function")?;
    let nu = &vr * eig.eigenvectors.column(kmin);
    let mut s: Vec<f64> = (&smat * &nu).iter().copied().collect();
    let mut h: Vec<f64> = (&hmat * &nu).iter().copied().collect();
    let hmean = h.iter().sum::<f64>() / ng as f64;
    let hscale = h.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-300);
    let k = -1.0 / hmean;
    for v in s.iter_mut().chain(h.iter_mut()) {
        *v *= k;
    }
    let h_spread = h.iter().map(|x| (x + 1.0).abs()).fold(0.0, f64::max);
    let is_switch = |g: usize| at.contains(&g);
    let keep: Vec<usize> = (0..ng)
        .filter(|&g| !is_switch(g) && !on_arc(grid[g]))
        .collect();
    let mut sign_changes = Vec::new();
    for w in keep.windows(2) {
        let (a, b) = (w[0], w[1]);
        // Not across the free arc: S is zero on it, and its sides may have either sign.
        if arc.is_some_and(|c| grid[a] < c.t_a && grid[b] > c.t_b) {
            continue;
        }
        if s[a] == 0.0 || s[a] * s[b] < 0.0 {
            let r = grid[a] + (grid[b] - grid[a]) * s[a] / (s[a] - s[b]);
            sign_changes.push(r);
        }
    }
    // A sign change within 1e-3 T of a junction of the free arc (the tolerance `flexmb design`
    // gives the switches) is the junction's: `S` leaves zero there, and the junction is placed
    // to that accuracy. The grid points between them are not counted as the wrong sign.
    let junction_tol = 1e-3 * t_f;
    let mut junction_offset = 0.0f64;
    let mut near_junction: Vec<(f64, f64)> = Vec::new();
    if let Some(a) = arc {
        sign_changes.retain(|&r| {
            for j in [a.t_a, a.t_b] {
                if (r - j).abs() <= junction_tol {
                    junction_offset = junction_offset.max((r - j).abs());
                    near_junction.push((r.min(j), r.max(j)));
                    return false;
                }
            }
            true
        });
    }
    let switch_offset = switches
        .iter()
        .map(|sw| {
            sign_changes
                .iter()
                .map(|r| (r - sw).abs())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let extra = sign_changes
        .iter()
        .filter(|r| switches.iter().all(|sw| (*r - sw).abs() > 0.01 * t_f))
        .count();
    let wrong: Vec<usize> = keep
        .iter()
        .copied()
        .filter(|&g| u[g] * s[g] > 0.0)
        .filter(|&g| {
            !near_junction
                .iter()
                .any(|&(lo, hi)| grid[g] >= lo - 1e-12 && grid[g] <= hi + 1e-12)
        })
        .collect();
    let wrong_sign = wrong.len();
    let smax_n = s.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let wrong_window = wrong
        .first()
        .map(|&a| (grid[a], grid[*wrong.last().unwrap_or(&a)]));
    let wrong_peak = wrong
        .iter()
        .map(|&g| s[g].abs() / smax_n)
        .fold(0.0, f64::max);
    let margin = (0..ng)
        .filter(|&g| !on_arc(grid[g]) && corners.iter().all(|sw| (grid[g] - sw).abs() > 0.02 * t_f))
        .map(|g| s[g].abs() / smax_n)
        .fold(f64::INFINITY, f64::min);
    let arc_check = match arc {
        Some(a) => Some(
            arc_check(shooter, a, &grid, &out, &s, &u, &nu, k, smax_n, n, m).map(|c| ArcCheck {
                junction_offset,
                ..c
            })?,
        ),
        None => None,
    };
    Ok(PmpCheck {
        arc: arc_check,
        t: grid,
        switches_checked: switches.len(),
        s,
        h,
        singular_values: order.iter().map(|&i| sv[i]).collect(),
        rank,
        sign_changes,
        switch_offset,
        extra_sign_changes: extra,
        wrong_sign,
        h_spread,
        h_raw: hmean.abs() / hscale,
        margin,
        nu: nu.iter().map(|v| v * k).collect(),
        wrong_window,
        wrong_peak,
    })
}
