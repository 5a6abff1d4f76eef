//! Modal analysis of the first-order system (78): the structure's modes at a state of the
//! zero-order motion, and the closed loop of the model's feedback law, at the initial state and
//! frozen at the table times along the maneuver.
//!
//! The free-joint form is the exact linearization of the nonlinear equations (18)-(19) about the
//! zero-order motion, so its closed-loop eigenvalues say whether the law, applied to the
//! nonlinear model, damps or excites each mode near that motion; the paper's form (59) ties the
//! joints to the elastic rotation at the hinges and may disagree ([`Verdict::disagreement`]).
//! Frozen-time eigenvalues of a time-varying system are a guide, not a proof: over a maneuver
//! slow against the modes, a mode that grows wherever it is frozen grows in the run.
//!
//! Saturation (`[control] force_limit`) is left out: the loops analysed are the unsaturated
//! laws.

use super::lqr::{self, on_piece, table_times, tabulate};
use crate::dynamics::DynamicsError;
use crate::first_order::FirstOrder;
use crate::model::{ControlLaw, FirstOrderForm, Model};
use nalgebra::{Complex, DMatrix, DVector};

/// One eigenvalue of a linearization, with the state entry that carries most of its mode.
#[derive(Debug, Clone)]
pub struct Mode {
    /// The eigenvalue `lambda` (1/s).
    pub eigenvalue: Complex<f64>,
    /// The position entry of the first-order state (or the velocity entry, for a mode without
    /// positions) with the largest share of the mode shape, by its state name (`beam2.q.1`).
    pub dominant: String,
    /// Whether that entry is an elastic coordinate (`q` or `p`): an elastic mode; else a
    /// rigid-body motion (`U`, `beta`, `V`, `omega`).
    pub elastic: bool,
}

impl Mode {
    /// `|Im lambda| / 2 pi` (Hz): 0 for a real eigenvalue.
    pub fn frequency_hz(&self) -> f64 {
        self.eigenvalue.im.abs() / std::f64::consts::TAU
    }
    /// `Re lambda` (1/s): positive where the mode grows.
    pub fn growth(&self) -> f64 {
        self.eigenvalue.re
    }
    /// `-Re lambda / |lambda|`.
    pub fn damping_ratio(&self) -> f64 {
        -self.eigenvalue.re / self.eigenvalue.norm().max(f64::MIN_POSITIVE)
    }
    /// Whether it grows: `Re lambda` above `1e-6 |lambda|` (and `1e-9`), what the rounding of
    /// an undamped mode's eigenvalue stays below.
    pub fn grows(&self) -> bool {
        self.growth() > 1e-6 * self.eigenvalue.norm() + 1e-9
    }
}

/// The eigenvalues of a linearization `A`: the rigid-body motions and the elastic modes.
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Eigenvalues at zero (`|lambda|` within `1e-4 sqrt(max |lambda|)`: a Jordan block at
    /// zero, a rigid-body position and its velocity, splits by a root of the rounding).
    pub at_zero: usize,
    /// The other eigenvalues (one of each complex pair, `Im > 0`) whose mode a rigid-body
    /// coordinate carries: the rigid-body motions of a linearization about a maneuver.
    pub rigid: Vec<Mode>,
    /// The elastic modes (one of each complex pair), by ascending `|lambda|`.
    pub elastic: Vec<Mode>,
}

impl Spectrum {
    /// The elastic modes that grow.
    pub fn growing(&self) -> impl Iterator<Item = &Mode> {
        self.elastic.iter().filter(|m| m.grows())
    }

    /// The elastic mode nearest `lambda`.
    fn nearest(&self, lambda: Complex<f64>) -> Option<&Mode> {
        (self.elastic.iter()).min_by(|a, b| {
            (a.eigenvalue - lambda)
                .norm()
                .total_cmp(&(b.eigenvalue - lambda).norm())
        })
    }
}

/// The energies of a first-order state `x1` that tell an elastic mode from a rigid-body
/// motion: the strain energy `1/2 x1^T S x1` ([`lqr::strain_matrix`]) and the kinetic energy
/// `1/2 x1^T M x1` ([`lqr::kinetic_matrix`]).
pub struct Energies<'a> {
    pub strain: &'a DMatrix<f64>,
    pub kinetic: &'a DMatrix<f64>,
    /// The position entries of each body's elastic coordinates in `x1`.
    pub bodies: &'a [std::ops::Range<usize>],
}

/// The spectrum of `a`, a first-order system over `[positions; velocities]` (`n_pos` of each),
/// `name(i)` naming state entry `i`. A mode is elastic where its shape stores at least 5 % of
/// its energy as strain (an undamped elastic mode: half of it, as much as kinetic energy; a
/// rigid-body motion: none); the entry named for it is the largest elastic coordinate of the
/// body that stores the most strain energy, for a rigid-body motion the largest position entry.
pub fn spectrum(
    a: &DMatrix<f64>,
    n_pos: usize,
    energy: &Energies,
    name: &dyn Fn(usize) -> String,
) -> Spectrum {
    let eig: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().collect();
    let scale = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let zero = (1e-4 * scale.sqrt()).max(1e-9);
    let mut out = Spectrum {
        at_zero: 0,
        rigid: Vec::new(),
        elastic: Vec::new(),
    };
    // The energy matrices as complex ones once, for the eigenvectors' quadratic forms.
    let strain = energy.strain.map(|x| Complex::new(x, 0.0));
    let kinetic = energy.kinetic.map(|x| Complex::new(x, 0.0));
    // `Re(v^H m)` entry by entry, and its sum over `r`, for `mv = m v`.
    let share =
        |v: &DVector<Complex<f64>>, mv: &DVector<Complex<f64>>, r: std::ops::Range<usize>| {
            r.map(|i| (v[i].conj() * mv[i]).re).sum::<f64>()
        };
    for &l in &eig {
        if l.norm() <= zero {
            out.at_zero += 1;
            continue;
        }
        if l.im < 0.0 {
            continue;
        }
        let v = eigenvector(a, l);
        let (sv, kv) = (&strain * &v, &kinetic * &v);
        let (u, t) = (share(&v, &sv, 0..v.len()), share(&v, &kv, 0..v.len()));
        let elastic = u > 0.05 * (u + t).max(f64::MIN_POSITIVE);
        let largest = |w: &dyn Fn(usize) -> f64, r: std::ops::Range<usize>| {
            r.max_by(|&i, &j| w(i).total_cmp(&w(j))).unwrap_or(0)
        };
        let i = if elastic {
            let body_strain = |r: &std::ops::Range<usize>| share(&v, &sv, r.clone());
            let body = (energy.bodies.iter())
                .max_by(|a, b| body_strain(a).total_cmp(&body_strain(b)))
                .cloned()
                .unwrap_or(0..n_pos);
            largest(&|i| v[i].norm(), body)
        } else {
            largest(&|i| v[i].norm(), 0..n_pos)
        };
        let mode = Mode {
            eigenvalue: l,
            dominant: name(i),
            elastic,
        };
        if elastic {
            out.elastic.push(mode);
        } else {
            out.rigid.push(mode);
        }
    }
    let by_norm = |x: &Mode, y: &Mode| x.eigenvalue.norm().total_cmp(&y.eigenvalue.norm());
    out.elastic.sort_by(by_norm);
    out.rigid.sort_by(by_norm);
    out
}

/// The eigenvector of `a` at its eigenvalue `lambda`, by two steps of inverse iteration from a
/// shift next to it (largest entry 1).
fn eigenvector(a: &DMatrix<f64>, lambda: Complex<f64>) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let shift = lambda + Complex::new(1e-9, 1e-9) * (1.0 + lambda.norm());
    let m = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(a[(i, j)], 0.0)
            - if i == j {
                shift
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let lu = m.lu();
    let mut v = DVector::from_element(n, Complex::new(1.0, 0.0));
    for _ in 0..2 {
        match lu.solve(&v) {
            Some(w) if w.iter().all(|c| c.re.is_finite() && c.im.is_finite()) => {
                let s = w.iter().map(|c| c.norm()).fold(0.0, f64::max).max(1e-300);
                v = w / Complex::new(s, 0.0);
            }
            _ => break,
        }
    }
    v
}

/// The structure's modes at the initial state: the spectrum of the free-joint system (78),
/// control off, at `t = 0` on the model's initial zero-order state.
pub fn initial_modes(model: &Model) -> Result<Spectrum, DynamicsError> {
    let mut plain = model.clone();
    plain.control.enabled = false;
    plain.control.law = ControlLaw::None;
    let mut fo = FirstOrder::new(&plain, FirstOrderForm::FreeJoint);
    let x0 = crate::zero_order::ZeroOrder::initial_state(&plain);
    // The inputs on the piece that starts at 0 (a torque that switches on at 0 is on).
    crate::dynamics::Dynamics::begin_segment(&mut fo, 0.0, 1e-9);
    let (open, _) = fo.open_system(0.0, x0.as_slice())?;
    let strain = lqr::strain_matrix(&fo);
    let kinetic = lqr::kinetic_matrix(&mut fo, 0.0, x0.as_slice())?;
    let bodies = elastic_blocks(&fo);
    let energy = Energies {
        strain: &strain,
        kinetic: &kinetic,
        bodies: &bodies,
    };
    Ok(spectrum(&open.a, fo.n_pos1(), &energy, &|i| {
        x1_name(&fo, i)
    }))
}

/// The position entries of each body's elastic coordinates in the first-order state of `fo`.
fn elastic_blocks(fo: &FirstOrder) -> Vec<std::ops::Range<usize>> {
    let lay = &fo.nl.layout;
    let qbase = fo.n_pos1() - lay.n_q_total();
    (0..lay.n_bodies)
        .map(|s| qbase + lay.q_off[s]..qbase + lay.q_off[s] + lay.n_q[s])
        .collect()
}

/// The name of entry `i` of the first-order state `x1` of `fo` (`beam2.q.1`).
fn x1_name(fo: &FirstOrder, i: usize) -> String {
    let name = crate::dynamics::Dynamics::state_name(fo, fo.n0() + i);
    name.trim_end_matches(" (first order)").to_string()
}

/// The closed loop of the model's feedback law in one first-order form, frozen at the table
/// times, with the open loop at the same times.
#[derive(Debug, Clone)]
pub struct Verdict {
    pub form: FirstOrderForm,
    pub times: Vec<f64>,
    pub open: Vec<Spectrum>,
    pub closed: Vec<Spectrum>,
}

/// Elastic modes of nearby frequencies that grow in the closed loop over some table times.
#[derive(Debug, Clone)]
pub struct Growing {
    /// The state entries that carry them (see [`Mode::dominant`]), the most frequent first.
    pub dominant: Vec<String>,
    /// Their frequency range (Hz) and largest growth rate (1/s) over the times they grow.
    pub frequency_hz: (f64, f64),
    pub growth: f64,
    /// The intervals of table times over which one of them grows (`[first, last]`, s).
    pub spans: Vec<(f64, f64)>,
    /// The amplification the frozen-time growth accumulates over those times,
    /// `exp(int max(Re lambda, 0) dt)` by the table's trapezoids: how much the modes' amplitude
    /// grows if the maneuver is slow against them.
    pub amplification: f64,
    /// Whether one of them still grows at the last table time: it then grows without bound
    /// after the maneuver.
    pub at_end: bool,
    /// Whether the law causes the growth: at each of those times the open loop's nearest
    /// elastic mode grows at less than half the rate (else the frozen open loop grows too, a
    /// centrifugal softening, say, that the law does not cure).
    pub by_the_law: bool,
}

impl Growing {
    /// Whether the growth matters: the amplitude at least doubles over the maneuver, or the
    /// modes grow at its end. (A frozen-time growth that a time-varying law's gains outrun
    /// within a fraction of a doubling does not.)
    pub fn significant(&self) -> bool {
        self.at_end || self.amplification >= 2.0
    }
}

impl Verdict {
    /// Whether no elastic mode grows significantly ([`Growing::significant`]).
    pub fn stable(&self) -> bool {
        self.growing().iter().all(|g| !g.significant())
    }

    /// The growing elastic modes, in groups of frequencies within 5 % of each other, fastest
    /// first.
    pub fn growing(&self) -> Vec<Growing> {
        // (frequency, table index, growth, dominant entry, whether the law causes it)
        let mut events: Vec<(f64, usize, f64, &str, bool)> = Vec::new();
        for (k, (c, o)) in self.closed.iter().zip(&self.open).enumerate() {
            for m in c.growing() {
                let open = o.nearest(m.eigenvalue).map_or(0.0, |n| n.growth());
                let by_law = open < 0.5 * m.growth();
                events.push((m.frequency_hz(), k, m.growth(), &m.dominant, by_law));
            }
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut groups: Vec<Vec<(f64, usize, f64, &str, bool)>> = Vec::new();
        for e in events {
            match groups.last_mut() {
                Some(g) if e.0 <= 1.05 * g.last().map_or(0.0, |l| l.0) => g.push(e),
                _ => groups.push(vec![e]),
            }
        }
        let mut out: Vec<Growing> = (groups.into_iter())
            .map(|g| {
                let mut names: Vec<(&str, usize)> = Vec::new();
                for e in &g {
                    match names.iter_mut().find(|(n, _)| *n == e.3) {
                        Some(n) => n.1 += 1,
                        None => names.push((e.3, 1)),
                    }
                }
                names.sort_by(|a, b| b.1.cmp(&a.1));
                let mut ks: Vec<usize> = g.iter().map(|e| e.1).collect();
                ks.sort_unstable();
                ks.dedup();
                let last = self.times.len() - 1;
                let at_end = ks.last() == Some(&last);
                // The largest growth at each of those times, over the half-intervals around it.
                let rate = |k: usize| {
                    (g.iter().filter(|e| e.1 == k))
                        .map(|e| e.2)
                        .fold(0.0, f64::max)
                };
                let dt = |k: usize| {
                    let (a, b) = (
                        self.times[k.saturating_sub(1)],
                        self.times[(k + 1).min(last)],
                    );
                    0.5 * (b - a)
                };
                let amplification = ks.iter().map(|&k| rate(k) * dt(k)).sum::<f64>().exp();
                let mut spans: Vec<(f64, f64)> = Vec::new();
                let mut prev: Option<usize> = None;
                for k in ks {
                    let t = self.times[k];
                    match (prev, spans.last_mut()) {
                        (Some(p), Some(span)) if p + 1 == k => span.1 = t,
                        _ => spans.push((t, t)),
                    }
                    prev = Some(k);
                }
                Growing {
                    dominant: names.into_iter().map(|(n, _)| n.to_string()).collect(),
                    frequency_hz: (g[0].0, g[g.len() - 1].0),
                    growth: g.iter().map(|e| e.2).fold(f64::MIN, f64::max),
                    spans,
                    amplification,
                    at_end,
                    by_the_law: g.iter().all(|e| e.4),
                }
            })
            .collect();
        out.sort_by(|a, b| b.growth.total_cmp(&a.growth));
        out
    }

    /// Whether this verdict and `other` (the other form's) disagree about stability.
    pub fn disagrees(&self, other: &Verdict) -> bool {
        self.stable() != other.stable()
    }
}

/// The table step (s) of the stability check of a model: its LQR's table step, else a
/// hundredth of the run (at most 0.1 s).
pub fn table_step(model: &Model) -> f64 {
    match &model.lqr {
        Some(w) if model.control.law == ControlLaw::Lqr => w.step,
        _ => (model.simulation.t_end / 100.0).min(0.1),
    }
}

/// The closed loop of the model's feedback law (direct velocity feedback or the LQR; `None`
/// without one) in the first-order form `form`, frozen at the table times of
/// [`table_step`] along the zero-order maneuver (the LQR's own design times for the LQR).
pub fn closed_loop(model: &Model, form: FirstOrderForm) -> Result<Option<Verdict>, DynamicsError> {
    if !model.control.enabled || model.actuators.is_empty() {
        return Ok(None);
    }
    let mut fo = FirstOrder::new(model, form);
    let strain = lqr::strain_matrix(&fo);
    // Per table time: (t, open-loop A, closed-loop A, kinetic-energy matrix).
    type Frozen = (f64, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);
    let frozen: Vec<Frozen> = match model.control.law {
        ControlLaw::None => return Ok(None),
        ControlLaw::DirectVelocityFeedback => {
            let Some(g) = fo.dvf_matrix() else {
                return Ok(None);
            };
            let gc = g * fo.velocity_sensors();
            let switches = crate::dynamics::Dynamics::breakpoints(&fo.zero);
            let times = table_times(model.simulation.t_end, table_step(model), &switches);
            let (systems, states) = tabulate(&mut fo, model, &times)?;
            let mut out = Vec::with_capacity(times.len());
            for (i, (o, x0)) in systems.into_iter().zip(&states).enumerate() {
                on_piece(&mut fo, &times, i);
                let kinetic = lqr::kinetic_matrix(&mut fo, times[i], x0.as_slice())?;
                let closed = &o.a + &o.b * &gc;
                out.push((times[i], o.a, closed, kinetic));
            }
            out
        }
        // The LQR a run uses is designed on the model's first-order form; on the nonlinear
        // model it acts on the deviation from the zero-order motion, `u = -K_k E_k (x - x_ref)`
        // (`Design::nonlinear_law`). Seen from the free-joint state `x1 = F_k (x - x_ref)`
        // (`F_k` the same map for the free-joint form, invertible) its gain is
        // `K_k E_k F_k^-1`. The paper's form of a law designed on the free-joint form is
        // analysed with the LQR designed on the paper's form, as a run in that form designs it.
        ControlLaw::Lqr
            if form == model.simulation.first_order || form == FirstOrderForm::Paper =>
        {
            let d = lqr::design(&mut fo, model)?;
            (0..d.times.len())
                .map(|k| {
                    let o = &d.systems[k];
                    let closed = &o.a - &o.b * d.gain(k);
                    (d.times[k], o.a.clone(), closed, d.kinetic[k].clone())
                })
                .collect()
        }
        ControlLaw::Lqr => {
            let mut fd = FirstOrder::new(model, model.simulation.first_order);
            let d = lqr::design(&mut fd, model)?;
            let run_maps = d.nonlinear_maps(&mut fd)?;
            let free_maps = d.nonlinear_maps(&mut fo)?;
            let (systems, states) = tabulate(&mut fo, model, &d.times)?;
            let mut out = Vec::with_capacity(d.times.len());
            for (k, (o, x0)) in systems.into_iter().zip(&states).enumerate() {
                let t = d.times[k];
                let f_inv = free_maps[k]
                    .0
                    .clone()
                    .try_inverse()
                    .ok_or_else(|| DynamicsError {
                        t,
                        message: "the free-joint first-order state map is singular".into(),
                    })?;
                let gain = d.gain(k) * &run_maps[k].0 * f_inv;
                on_piece(&mut fo, &d.times, k);
                let kinetic = lqr::kinetic_matrix(&mut fo, t, x0.as_slice())?;
                let closed = &o.a - &o.b * gain;
                out.push((t, o.a, closed, kinetic));
            }
            out
        }
    };
    let (n_pos, bodies) = (fo.n_pos1(), elastic_blocks(&fo));
    let name = |i: usize| x1_name(&fo, i);
    let mut v = Verdict {
        form,
        times: Vec::new(),
        open: Vec::new(),
        closed: Vec::new(),
    };
    // The LQR's table runs past the horizon (its tail): the run's times only.
    for (t, open, closed, kinetic) in frozen {
        if t > model.simulation.t_end + 1e-9 {
            break;
        }
        let energy = Energies {
            strain: &strain,
            kinetic: &kinetic,
            bodies: &bodies,
        };
        v.times.push(t);
        v.open.push(spectrum(&open, n_pos, &energy, &name));
        v.closed.push(spectrum(&closed, n_pos, &energy, &name));
    }
    Ok(Some(v))
}
