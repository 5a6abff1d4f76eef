//! Bang-singular-bang maneuvers: the design with a free arc on which the torque follows the
//! closed-form singular control `u_sing = -lambda^T [f,[f,b]] / lambda^T [b,[f,b]]` (Lie
//! brackets by central differences), its least miss at shorter times, and the arc's part of
//! Pontryagin's check (`S = 0`, `|u| < M`, the generalized Legendre-Clebsch condition).

use super::levenberg_marquardt::levenberg_marquardt;
use super::pontryagin::{pmp_check_singular, PmpCheck};
use super::reduced_gradient::shortest_reaching;
use super::shooting::{clamped, switch_times, Profiled, Shooter};
use super::ManeuverDesign;
use crate::dynamics::DynamicsError;
use crate::model::{Interpolation, Profile};
use nalgebra::DVector;

/// Pontryagin's conditions on the free arc `[t_a, t_b]` of a [`SingularDesign`].
#[derive(Debug, Clone)]
pub struct ArcCheck {
    pub t_a: f64,
    pub t_b: f64,
    /// Largest `|S| / max |S|` on the arc (zero on a singular arc; the cells make it finite).
    pub s_peak: f64,
    /// Largest distance (s) of a sign change of `S` from a junction `t_a`, `t_b` within 1e-3 T
    /// of it (0 if none): such a change is the junction's, not an extra one.
    pub junction_offset: f64,
    /// Largest `|u| / M` on the arc (below 1: the torque is off the limit).
    pub u_peak: f64,
    /// The closed-form singular control `u_sing = -lambda^T [f,[f,b]] / lambda^T [b,[f,b]]`
    /// (from `S = dS/dt = d2S/dt2 = 0`, Lie brackets by central differences) at the arc's
    /// grid points, `(t, u_sing)` (N m).
    pub u_sing: Vec<(f64, f64)>,
    /// Largest `|u_k - mean of u_sing over cell k| / M`: how far the designed cells are from
    /// the closed-form singular control.
    pub u_sing_gap: f64,
    /// The mean of `u_sing` on each cell (N m).
    pub u_sing_cells: Vec<f64>,
    /// Smallest and largest `-lambda^T [b,[f,b]] = -d/du (d2S/dt2)` on the arc, relative to
    /// `max |S|` (s^-2): the generalized Legendre-Clebsch condition wants it `>= 0`.
    pub glc: (f64, f64),
}

/// A bang-singular-bang maneuver: arcs at the limit before and after a free arc `[t_a, t_b]`
/// on which the torque is piecewise constant on `K` equal cells, inside the limits. Where the
/// minimum-time optimum has a singular arc (`S = lambda^T b = 0` on an interval), no bang-bang
/// profile meets Pontryagin's sign condition; this one does, to a tolerance that shrinks with
/// the cells (README "Maneuver design").
#[derive(Debug, Clone)]
pub struct SingularDesign {
    /// The torque limit (N m).
    pub max_torque: f64,
    /// Sign of the first bang arc; the arcs before the free arc alternate from it.
    pub sign: f64,
    /// Lengths of the bang arcs before the free arc (s).
    pub before: Vec<f64>,
    pub t_a: f64,
    pub t_b: f64,
    /// Torque on the cells of `[t_a, t_b]` (N m).
    pub values: Vec<f64>,
    /// Sign of the first bang arc after the free arc; they alternate from it.
    pub after_sign: f64,
    /// Lengths of the bang arcs after the free arc (s).
    pub after: Vec<f64>,
    pub t_final: f64,
    /// Largest |x_i(T) - target_i|.
    pub miss: f64,
    /// Reduced gradient of `T` at the end of the descent (zero at a minimum).
    pub reduced_gradient: f64,
}

impl SingularDesign {
    /// The parameters `[before.., t_b - t_a, after.., u_k / M..]`.
    fn params(&self) -> Vec<f64> {
        let mut p = self.before.clone();
        p.push(self.t_b - self.t_a);
        p.extend(&self.after);
        p.extend(self.values.iter().map(|u| u / self.max_torque));
        p
    }

    /// The design with parameters `p` (as [`SingularDesign::params`]).
    fn with_params(&self, p: &[f64]) -> SingularDesign {
        let (m, r) = (self.before.len(), self.after.len());
        let before = p[..m].to_vec();
        let t_a: f64 = before.iter().sum();
        let t_b = t_a + p[m];
        let after = p[m + 1..m + 1 + r].to_vec();
        SingularDesign {
            before,
            t_a,
            t_b,
            t_final: t_b + after.iter().sum::<f64>(),
            after,
            values: p[m + 1 + r..].iter().map(|v| v * self.max_torque).collect(),
            ..self.clone()
        }
    }

    /// The switch times of the bang arcs (not the junctions `t_a`, `t_b`).
    pub fn switches(&self) -> Vec<f64> {
        let mut out = switch_times(&self.before);
        out.extend(switch_times(&self.after).iter().map(|s| s + self.t_b));
        out
    }

    /// The profile: a `table` with `hold` interpolation (the bang arcs and the cells are its
    /// pieces), 0 after `T`.
    pub fn profile(&self) -> Profile {
        let mut t = vec![0.0];
        let mut value = Vec::new();
        let mut acc = 0.0;
        for (i, d) in self.before.iter().enumerate() {
            value.push(self.sign * self.max_torque * if i % 2 == 0 { 1.0 } else { -1.0 });
            acc += d;
            t.push(acc);
        }
        let k = self.values.len();
        for (i, &u) in self.values.iter().enumerate() {
            value.push(u);
            t.push(if i + 1 == k {
                self.t_b
            } else {
                self.t_a + (self.t_b - self.t_a) * (i + 1) as f64 / k as f64
            });
        }
        let mut acc = self.t_b;
        for (i, d) in self.after.iter().enumerate() {
            value.push(self.after_sign * self.max_torque * if i % 2 == 0 { 1.0 } else { -1.0 });
            acc += d;
            t.push(acc);
        }
        // The value at T itself (the profile is 0 after).
        value.push(*value.last().unwrap_or(&0.0));
        Profile::Table {
            t,
            value,
            interpolation: Interpolation::Hold,
        }
    }

    /// The same profile on `2 K` cells (each cell split in two).
    fn refined(&self) -> SingularDesign {
        SingularDesign {
            values: self.values.iter().flat_map(|&u| [u, u]).collect(),
            ..self.clone()
        }
    }
}

/// The bang-singular-bang designs that follow from the bang-bang `bang` whose check `pmp`
/// shows the signature of a singular arc (`u S > 0` only where `|S|` hovers near zero, in
/// `pmp.wrong_window`): the free arc starts as that window (widened by 5 % on each side), its
/// cells as the means of the bang-bang torque on them, the bang arcs as the bang-bang's outside
/// it; then `T` is descended along the solutions that reach the target (as the bang-bang
/// design, [`shortest_weighted`](super::shortest_weighted)), for `cells[0]` cells, then from
/// that answer with each cell split, `cells[1]`, and so on (each a power-of-two multiple of the
/// one before). One design per entry of `cells`; `Err` if there is no wrong-sign window or a
/// descent cannot reach the target.
pub fn design_singular(
    shooter: &mut Shooter,
    bang: &ManeuverDesign,
    pmp: &PmpCheck,
    cells: &[usize],
) -> Result<Vec<SingularDesign>, String> {
    let (wa, wb) = pmp
        .wrong_window
        .ok_or("the bang-bang design meets the sign condition; there is no singular arc")?;
    let t_f = bang.t_final;
    let pad = 0.05 * (wb - wa);
    let (t_a, t_b) = ((wa - pad).max(0.0), (wb + pad).min(t_f));
    let profile = bang.profile();
    let ends = |lo: f64, hi: f64| -> Vec<f64> {
        let mut e = vec![lo];
        e.extend(bang.switches.iter().copied().filter(|&s| s > lo && s < hi));
        e.push(hi);
        e.windows(2).map(|w| w[1] - w[0]).collect()
    };
    let before = ends(0.0, t_a);
    let after = ends(t_b, t_f);
    let k0 = *cells.first().ok_or("no cell count")?;
    // Mean of the bang-bang torque on each cell (midpoint rule on 200 points a cell: the
    // starting guess only).
    let h = (t_b - t_a) / k0 as f64;
    let values = (0..k0)
        .map(|c| {
            (0..200)
                .map(|i| profile.value(t_a + h * (c as f64 + (i as f64 + 0.5) / 200.0)))
                .sum::<f64>()
                / 200.0
        })
        .collect();
    let mut cur = SingularDesign {
        max_torque: shooter.max_torque,
        sign: bang.amplitude.signum(),
        before,
        t_a,
        t_b,
        values,
        after_sign: profile.value(0.5 * (t_b + t_f)).signum(),
        after,
        t_final: t_f,
        miss: f64::INFINITY,
        reduced_gradient: f64::INFINITY,
    };
    let mut out = Vec::new();
    for &k in cells {
        while cur.values.len() < k {
            cur = cur.refined();
        }
        if cur.values.len() != k {
            return Err(format!(
                "cell counts {cells:?}: each must be a power-of-two multiple of the one before"
            ));
        }
        let mut t_prev = f64::INFINITY;
        for _ in 0..SINGULAR_ITER {
            cur = shortest_durations(shooter, &cur)?;
            // The torque on the cells from the costates: the closed-form singular control,
            // its mean on each cell (within the limits). 401 grid points: 3 200 RK4 steps of the
            // costates, 3 more points a cell on the arc.
            let check = pmp_check_singular(shooter, &cur, 401)?;
            let arc = check.arc.as_ref().ok_or("no arc check")?;
            let moved = cur
                .values
                .iter()
                .zip(&arc.u_sing_cells)
                .map(|(a, b)| (a - b.clamp(-cur.max_torque, cur.max_torque)).abs())
                .fold(0.0, f64::max);
            for (v, u) in cur.values.iter_mut().zip(&arc.u_sing_cells) {
                *v = u.clamp(-cur.max_torque, cur.max_torque);
            }
            // Converged: the cells move by less than 1e-5 of the limit, or T by less than 1e-11 of
            // itself (the noise of the costates' finite differences is ~1e-6 of the limit).
            let done = moved < 1e-5 * cur.max_torque || (t_prev - cur.t_final).abs() < 1e-11 * t_f;
            t_prev = cur.t_final;
            if done {
                break;
            }
        }
        cur = shortest_durations(shooter, &cur)?;
        out.push(cur.clone());
    }
    Ok(out)
}

/// The least miss of bang-singular-bang profiles of `design`'s structure (as many bang arcs,
/// cells) of duration `t_final`: Levenberg-Marquardt over the durations (the last bang arc takes
/// the rest of `t_final`) and the cell torques (within the limits), from `design` scaled to
/// `t_final`.
pub fn min_miss_singular(shooter: &mut Shooter, design: &SingularDesign, t_final: f64) -> f64 {
    let scale = t_final / design.t_final;
    let all = design.params();
    let nd = design.before.len() + 1 + design.after.len();
    let mut p0: Vec<f64> = all[..nd - 1].iter().map(|x| x * scale).collect();
    p0.extend(&all[nd..]);
    let rebuild = |p: &[f64]| -> Option<SingularDesign> {
        let used: f64 = p[..nd - 1].iter().sum();
        let last = t_final - used;
        if last <= 0.0 {
            return None;
        }
        let mut q = p[..nd - 1].to_vec();
        q.push(last);
        q.extend(&p[nd - 1..]);
        Some(design.with_params(&q))
    };
    let project = |p: &mut [f64]| {
        for (i, x) in p.iter_mut().enumerate() {
            *x = if i < nd - 1 {
                x.clamp(1e-9 * t_final, t_final)
            } else {
                x.clamp(-1.0, 1.0)
            };
        }
    };
    let mut f = |p: &[f64]| match rebuild(p) {
        Some(d) => shooter.miss(&d.profile(), t_final),
        None => Err("the pieces are longer than T".to_string()),
    };
    levenberg_marquardt(&mut f, &p0, 1e-6 * t_final, &project, 60).map_or(f64::INFINITY, |r| r.miss)
}

/// Rounds of [`design_singular`]: cells from the singular control, then durations.
const SINGULAR_ITER: usize = 12;

/// `design` with its cell torques fixed and its durations (bang arcs and free arc) restored to
/// the target and descended to the least `T` ([`shortest_reaching`]).
fn shortest_durations(
    shooter: &mut Shooter,
    design: &SingularDesign,
) -> Result<SingularDesign, String> {
    let t_f = design.t_final;
    let (floor, cap) = (1e-9 * t_f, 10.0 * t_f);
    let nd = design.before.len() + 1 + design.after.len();
    let project = clamped(floor, cap);
    let all = design.params();
    let values = all[nd..].to_vec();
    let mut f = |p: &[f64]| {
        let mut q = p.to_vec();
        q.extend(&values);
        let d = design.with_params(&q);
        shooter.miss(&d.profile(), d.t_final)
    };
    let r = shortest_reaching(&mut f, &all[..nd], 1e-6 * t_f, &project, 60).ok_or_else(|| {
        format!(
            "the bang-singular-bang profile with {} cells does not reach the target",
            design.values.len()
        )
    })?;
    let mut q = r.p.clone();
    q.extend(&values);
    let mut d = SingularDesign {
        reduced_gradient: r.reduced_gradient,
        ..design.with_params(&q)
    };
    d.miss = shooter.miss(&d.profile(), d.t_final)?.amax();
    Ok(d)
}

/// Lie brackets of the zero-order fields at `x` (time `t`): `f = x_dot(u = 0)`,
/// `b = x_dot(u = 1) - f`; returns `([f,b], [f,[f,b]], [b,[f,b]])` with
/// `[X,Y] = DY X - DX Y`, directional derivatives by central differences. Along a trajectory
/// `dS/dt = lambda^T [f,b]` and `d2S/dt2 = lambda^T [f,[f,b]] + u lambda^T [b,[f,b]]`.
struct Brackets<'a> {
    zero: &'a mut dyn Profiled,
    one: &'a mut dyn Profiled,
    t: f64,
    n: usize,
}

/// A vector field of the bracket computation, evaluated on the brackets' own state.
type VectorField<'a, 'b> =
    dyn FnMut(&mut Brackets<'b>, &[f64]) -> Result<DVector<f64>, DynamicsError> + 'a;

impl<'s> Brackets<'s> {
    fn f(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        let mut d = vec![0.0; self.n];
        self.zero.rhs(self.t, x, &mut d)?;
        Ok(DVector::from_vec(d))
    }
    fn b(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        let mut d = vec![0.0; self.n];
        self.one.rhs(self.t, x, &mut d)?;
        Ok(DVector::from_vec(d) - self.f(x)?)
    }
    /// `(W(x + h V) - W(x - h V)) / 2h`, `h |V|_inf = delta (1 + |x|_inf)`.
    fn along(
        &mut self,
        w: &mut VectorField<'_, 's>,
        x: &[f64],
        v: &DVector<f64>,
        delta: f64,
    ) -> Result<DVector<f64>, DynamicsError> {
        let xs = DVector::from_column_slice(x);
        let h = delta * (1.0 + xs.amax()) / v.amax().max(1e-300);
        let a = w(self, (&xs + v * h).as_slice())?;
        let b = w(self, (&xs - v * h).as_slice())?;
        Ok((a - b) / (2.0 * h))
    }
    /// `[f,b]` at `x`.
    fn fb(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        const D: f64 = 1e-5;
        let (f, b) = (self.f(x)?, self.b(x)?);
        let db_f = self.along(&mut |s, y| s.b(y), x, &f, D)?;
        let df_b = self.along(&mut |s, y| s.f(y), x, &b, D)?;
        Ok(db_f - df_b)
    }
    fn all(&mut self, x: &[f64]) -> Result<[DVector<f64>; 3], DynamicsError> {
        const D: f64 = 1e-4;
        let (f, b, g) = (self.f(x)?, self.b(x)?, self.fb(x)?);
        let dg_f = self.along(&mut |s, y| s.fb(y), x, &f, D)?;
        let dg_b = self.along(&mut |s, y| s.fb(y), x, &b, D)?;
        let df_g = self.along(&mut |s, y| s.f(y), x, &g, D)?;
        let db_g = self.along(&mut |s, y| s.b(y), x, &g, D)?;
        Ok([g, dg_f - df_g, dg_b - db_g])
    }
}

/// The free-arc part of [`check_profile`](super::pontryagin): `S`, `u`, the
/// singular control and the generalized Legendre-Clebsch condition on the grid points of
/// `[t_a, t_b]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn arc_check(
    shooter: &Shooter,
    a: &SingularDesign,
    grid: &[f64],
    out: &[Vec<f64>],
    s: &[f64],
    u: &[f64],
    nu: &DVector<f64>,
    scale: f64,
    smax: f64,
    n: usize,
    m: usize,
) -> Result<ArcCheck, String> {
    let constant = |u: f64| Profile::Table {
        t: vec![0.0, 2.0 * a.t_final + 1.0],
        value: vec![u, u],
        interpolation: Interpolation::Hold,
    };
    let mut one = shooter.system(&constant(1.0));
    let mut zero = shooter.system(&constant(0.0));
    let inside: Vec<usize> = (0..grid.len())
        .filter(|&g| grid[g] > a.t_a && grid[g] < a.t_b)
        .collect();
    let s_peak = inside
        .iter()
        .map(|&g| s[g].abs() / smax)
        .fold(0.0, f64::max);
    let u_peak = inside
        .iter()
        .map(|&g| u[g].abs() / a.max_torque)
        .fold(0.0, f64::max);
    let mut u_sing = Vec::new();
    let (mut glc_lo, mut glc_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &g in &inside {
        let t = grid[g];
        let z = &out[g];
        let mut lam = DVector::zeros(n);
        for c in 0..m {
            lam += DVector::from_column_slice(&z[n * (1 + c)..n * (2 + c)]) * (nu[c] * scale);
        }
        zero.begin_segment(t, t);
        one.begin_segment(t, t);
        let mut br = Brackets {
            zero: zero.as_mut(),
            one: one.as_mut(),
            t,
            n,
        };
        let [_, ffb, bfb] = br.all(&z[..n]).map_err(|e| e.to_string())?;
        let (c0, c1) = (lam.dot(&ffb), lam.dot(&bfb));
        u_sing.push((t, -c0 / c1));
        glc_lo = glc_lo.min(-c1 / smax);
        glc_hi = glc_hi.max(-c1 / smax);
    }
    let k = a.values.len();
    let h = (a.t_b - a.t_a) / k as f64;
    let mut u_sing_gap = 0.0f64;
    let mut u_sing_cells = Vec::with_capacity(k);
    for (c, &uc) in a.values.iter().enumerate() {
        let lo = a.t_a + h * c as f64;
        let pts: Vec<f64> = u_sing
            .iter()
            .filter(|(t, _)| *t >= lo && *t < lo + h)
            .map(|p| p.1)
            .collect();
        let mean = if pts.is_empty() {
            uc
        } else {
            pts.iter().sum::<f64>() / pts.len() as f64
        };
        u_sing_gap = u_sing_gap.max((uc - mean).abs() / a.max_torque);
        u_sing_cells.push(mean);
    }
    Ok(ArcCheck {
        junction_offset: 0.0,
        t_a: a.t_a,
        t_b: a.t_b,
        s_peak,
        u_peak,
        u_sing,
        u_sing_gap,
        u_sing_cells,
        glc: (glc_lo, glc_hi),
    })
}
