//! The symbolic scalar [`Sym`] that traces the runtime's formulation: the generic assembly of
//! `flexmb_runtime` (written once over its `Scalar`) runs on `Sym` at build time and records
//! the expression graph of what it computes, which `python/expand.py` rebuilds in CasADi.
//!
//! The graph is hash-consed (one node per distinct operation on distinct operands) and folds
//! constants as it is built: an operation on constants is its value, and `x * 0`, `x + 0`,
//! `x * 1`, `x - x`, `-(-x)` are simplified away. So the structural zeros of a scene (a
//! state entry it holds at zero, a number of the model that is exactly zero) vanish from the
//! graph as the arithmetic meets them, as CasADi's own simplification would make them vanish.
//!
//! A `Sym` is a `Copy` index into a thread-local graph ([`Trace`] owns it for one tracing), so
//! nalgebra's fixed-size matrices of `Sym` work as they do for `f64`. Control flow that depends
//! on values cannot be traced: comparing two non-constant `Sym` panics with a message that says
//! so (the formulation must decide such branches from the scene's structure, or skip them when
//! `Scalar::TRACED`); the build then fails with that message.

use flexmb_runtime::scalar::{Lift, Scalar};
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;

/// One operation of the graph. Operands are node indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Op {
    /// A constant, by its bits (so that the node can be hash-consed).
    Const(u64),
    /// Entry `index` of input `slot` of the traced function.
    Input {
        slot: u32,
        index: u32,
    },
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Neg(u32),
    Sin(u32),
    Cos(u32),
    Sqrt(u32),
}

impl Op {
    /// The name `expand.py` knows the operation by.
    pub fn name(&self) -> &'static str {
        match self {
            Op::Const(_) => "const",
            Op::Input { .. } => "input",
            Op::Add(..) => "add",
            Op::Sub(..) => "sub",
            Op::Mul(..) => "mul",
            Op::Div(..) => "div",
            Op::Neg(_) => "neg",
            Op::Sin(_) => "sin",
            Op::Cos(_) => "cos",
            Op::Sqrt(_) => "sqrt",
        }
    }
}

#[derive(Default)]
struct Graph {
    nodes: Vec<Op>,
    index: HashMap<Op, u32>,
}

thread_local! {
    static GRAPH: RefCell<Graph> = RefCell::new(Graph::default());
}

fn node(op: Op) -> Sym {
    GRAPH.with(|g| {
        let mut g = g.borrow_mut();
        if let Some(&i) = g.index.get(&op) {
            return Sym(i);
        }
        let i = u32::try_from(g.nodes.len()).expect("a traced graph of more than 2^32 nodes");
        g.nodes.push(op);
        g.index.insert(op, i);
        Sym(i)
    })
}

fn op_of(s: Sym) -> Op {
    GRAPH.with(|g| g.borrow().nodes[s.0 as usize])
}

/// A node of the traced expression graph.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Sym(u32);

impl Sym {
    /// The constant `v`.
    pub fn constant(v: f64) -> Sym {
        // One node for 0 and -0 (x * 0 folds to +0 either way).
        let v = if v == 0.0 { 0.0 } else { v };
        node(Op::Const(v.to_bits()))
    }

    /// Entry `index` of the traced function's input `slot`.
    pub fn input(slot: usize, index: usize) -> Sym {
        node(Op::Input {
            slot: slot as u32,
            index: index as u32,
        })
    }

    /// The node's index in the graph.
    pub fn id(&self) -> u32 {
        self.0
    }

    /// The constant's value (`None` for a node that is not constant).
    pub fn value(&self) -> Option<f64> {
        match op_of(*self) {
            Op::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    /// Whether the node is the constant 0 (a structural zero).
    pub fn is_zero(&self) -> bool {
        self.value() == Some(0.0)
    }

    fn is_one(&self) -> bool {
        self.value() == Some(1.0)
    }

    fn unary(self, f: fn(f64) -> f64, op: fn(u32) -> Op) -> Sym {
        match self.value() {
            Some(v) => Sym::constant(f(v)),
            None => node(op(self.0)),
        }
    }

    fn add_(self, b: Sym) -> Sym {
        match (self.value(), b.value()) {
            (Some(x), Some(y)) => Sym::constant(x + y),
            (Some(x), _) if x == 0.0 => b,
            (_, Some(y)) if y == 0.0 => self,
            _ => {
                if let Op::Neg(n) = op_of(b) {
                    return self.sub_(Sym(n));
                }
                let (l, r) = if self.0 <= b.0 { (self, b) } else { (b, self) };
                node(Op::Add(l.0, r.0))
            }
        }
    }

    fn sub_(self, b: Sym) -> Sym {
        if self == b {
            return Sym::constant(0.0);
        }
        match (self.value(), b.value()) {
            (Some(x), Some(y)) => Sym::constant(x - y),
            (Some(x), _) if x == 0.0 => b.neg_(),
            (_, Some(y)) if y == 0.0 => self,
            _ => {
                if let Op::Neg(n) = op_of(b) {
                    return self.add_(Sym(n));
                }
                node(Op::Sub(self.0, b.0))
            }
        }
    }

    fn mul_(self, b: Sym) -> Sym {
        match (self.value(), b.value()) {
            (Some(x), Some(y)) => Sym::constant(x * y),
            (Some(x), _) if x == 0.0 => self,
            (_, Some(y)) if y == 0.0 => b,
            (Some(x), _) if x == 1.0 => b,
            (_, Some(y)) if y == 1.0 => self,
            (Some(x), _) if x == -1.0 => b.neg_(),
            (_, Some(y)) if y == -1.0 => self.neg_(),
            _ => {
                let (l, r) = if self.0 <= b.0 { (self, b) } else { (b, self) };
                node(Op::Mul(l.0, r.0))
            }
        }
    }

    fn div_(self, b: Sym) -> Sym {
        match (self.value(), b.value()) {
            (Some(x), Some(y)) => Sym::constant(x / y),
            (Some(x), _) if x == 0.0 => self,
            _ if b.is_one() => self,
            _ => node(Op::Div(self.0, b.0)),
        }
    }

    fn neg_(self) -> Sym {
        if let Some(v) = self.value() {
            return Sym::constant(-v);
        }
        match op_of(self) {
            Op::Neg(n) => Sym(n),
            Op::Sub(a, b) => node(Op::Sub(b, a)),
            _ => node(Op::Neg(self.0)),
        }
    }
}

/// One tracing: a fresh graph on this thread, and, at the end, the nodes the outputs need.
pub struct Trace;

impl Trace {
    /// Starts a tracing with an empty graph (the nodes of an earlier one are gone).
    pub fn begin() -> Trace {
        GRAPH.with(|g| *g.borrow_mut() = Graph::default());
        Trace
    }

    /// The graph's nodes that `outputs` depend on, in an order where operands come first, as
    /// `(node id, operation)`, and the outputs' node ids.
    pub fn finish(self, outputs: &[Vec<Sym>]) -> Traced {
        let nodes = GRAPH.with(|g| g.borrow().nodes.clone());
        let mut used = vec![false; nodes.len()];
        let mut stack: Vec<u32> = outputs.iter().flatten().map(|s| s.0).collect();
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut used[i as usize], true) {
                continue;
            }
            match nodes[i as usize] {
                Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => {
                    stack.extend([a, b])
                }
                Op::Neg(a) | Op::Sin(a) | Op::Cos(a) | Op::Sqrt(a) => stack.push(a),
                Op::Const(_) | Op::Input { .. } => {}
            }
        }
        // Operands are created before the nodes that use them: index order is topological.
        let ops = (0..nodes.len())
            .filter(|&i| used[i])
            .map(|i| (i as u32, nodes[i]))
            .collect();
        Traced {
            ops,
            outputs: outputs
                .iter()
                .map(|o| o.iter().map(|s| s.0).collect())
                .collect(),
        }
    }
}

/// A traced function: its operations (operands first) and its outputs as node ids.
#[derive(Debug, Clone)]
pub struct Traced {
    pub ops: Vec<(u32, Op)>,
    pub outputs: Vec<Vec<u32>>,
}

/// A traced function split by [`Traced::hoist`].
#[derive(Debug, Clone)]
pub struct Hoisted {
    /// The numbers (input slot 0) -> the values `main` takes in their place (one output).
    pub prepare: Traced,
    pub main: Traced,
}

/// The operands of `op`.
fn operands(op: Op) -> impl Iterator<Item = u32> {
    let (a, b) = match op {
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => (Some(a), Some(b)),
        Op::Neg(a) | Op::Sin(a) | Op::Cos(a) | Op::Sqrt(a) => (Some(a), None),
        Op::Const(_) | Op::Input { .. } => (None, None),
    };
    a.into_iter().chain(b)
}

impl Traced {
    /// Evaluates the graph at the given inputs (`inputs[slot][index]`), in `f64`: how the tests
    /// check a trace against the formulation it came from.
    pub fn eval(&self, inputs: &[&[f64]]) -> Vec<Vec<f64>> {
        let mut val: HashMap<u32, f64> = HashMap::with_capacity(self.ops.len());
        for &(i, op) in &self.ops {
            let g = |k: u32| val[&k];
            let v = match op {
                Op::Const(b) => f64::from_bits(b),
                Op::Input { slot, index } => inputs[slot as usize][index as usize],
                Op::Add(a, b) => g(a) + g(b),
                Op::Sub(a, b) => g(a) - g(b),
                Op::Mul(a, b) => g(a) * g(b),
                Op::Div(a, b) => g(a) / g(b),
                Op::Neg(a) => -g(a),
                Op::Sin(a) => g(a).sin(),
                Op::Cos(a) => g(a).cos(),
                Op::Sqrt(a) => g(a).sqrt(),
            };
            val.insert(i, v);
        }
        self.outputs
            .iter()
            .map(|o| o.iter().map(|k| val[k]).collect())
            .collect()
    }

    /// The function split in two at the inputs of `slot` (the model's numbers): `prepare`
    /// computes, from those inputs alone (its input slot 0), every value that depends on them
    /// and on nothing else where the rest of the graph reads it; `main` is the graph with those
    /// values as its inputs of `slot` in place of the numbers. A caller runs `prepare` once per
    /// model and `main` once per call, so that what is constant over a run (sums of masses,
    /// products of inertias and hinge points) is not computed again in every right-hand side.
    /// `main` evaluated at `prepare`'s outputs equals the whole function.
    pub fn hoist(&self, slot: u32) -> Hoisted {
        #[derive(Clone, Copy, PartialEq)]
        enum Dep {
            Constant,
            Numbers,
            Other,
        }
        let mut dep: HashMap<u32, Dep> = HashMap::with_capacity(self.ops.len());
        let join = |a: Dep, b: Dep| match (a, b) {
            (Dep::Other, _) | (_, Dep::Other) => Dep::Other,
            (Dep::Numbers, _) | (_, Dep::Numbers) => Dep::Numbers,
            _ => Dep::Constant,
        };
        for &(i, op) in &self.ops {
            let d = match op {
                Op::Const(_) => Dep::Constant,
                Op::Input { slot: s, .. } if s == slot => Dep::Numbers,
                Op::Input { .. } => Dep::Other,
                _ => operands(op).fold(Dep::Constant, |acc, a| join(acc, dep[&a])),
            };
            dep.insert(i, d);
        }
        // The frontier: values of the numbers alone that an other node or an output reads.
        let mut frontier: Vec<u32> = Vec::new();
        let mut index: HashMap<u32, u32> = HashMap::new();
        let mut take = |i: u32, frontier: &mut Vec<u32>| {
            if dep[&i] == Dep::Numbers && !index.contains_key(&i) {
                index.insert(i, frontier.len() as u32);
                frontier.push(i);
            }
        };
        for &(i, op) in &self.ops {
            if dep[&i] == Dep::Other {
                for a in operands(op) {
                    take(a, &mut frontier);
                }
            }
        }
        for &o in self.outputs.iter().flatten() {
            take(o, &mut frontier);
        }
        // `prepare`: the nodes the frontier needs, the numbers its input slot 0.
        let pre_ops: Vec<(u32, Op)> = (self.ops.iter())
            .filter(|(i, _)| dep[i] != Dep::Other)
            .map(|&(i, op)| match op {
                Op::Input { index, .. } => (i, Op::Input { slot: 0, index }),
                _ => (i, op),
            })
            .collect();
        let prepare = Traced {
            ops: pre_ops,
            outputs: vec![frontier.clone()],
        }
        .pruned();
        // `main`: the frontier read from the inputs of `slot`, the rest of the numbers' nodes gone.
        let main_ops: Vec<(u32, Op)> = (self.ops.iter())
            .filter_map(|&(i, op)| match (dep[&i], index.get(&i)) {
                (_, Some(&k)) => Some((i, Op::Input { slot, index: k })),
                (Dep::Numbers, None) => None,
                _ => Some((i, op)),
            })
            .collect();
        let main = Traced {
            ops: main_ops,
            outputs: self.outputs.clone(),
        }
        .pruned();
        Hoisted { prepare, main }
    }

    /// The operations the outputs need, in their order.
    fn pruned(self) -> Traced {
        let ops: HashMap<u32, Op> = self.ops.iter().copied().collect();
        let mut used: std::collections::HashSet<u32> = Default::default();
        let mut stack: Vec<u32> = self.outputs.iter().flatten().copied().collect();
        while let Some(i) = stack.pop() {
            if used.insert(i) {
                stack.extend(operands(ops[&i]));
            }
        }
        Traced {
            ops: self
                .ops
                .into_iter()
                .filter(|(i, _)| used.contains(i))
                .collect(),
            outputs: self.outputs,
        }
    }

    /// Arithmetic operations (every node but constants and inputs).
    pub fn operations(&self) -> usize {
        (self.ops.iter())
            .filter(|(_, op)| !matches!(op, Op::Const(_) | Op::Input { .. }))
            .count()
    }

    /// The graph as `expand.py` reads it: `{"ops": [[id, name, operands or value...]],
    /// "outputs": [[ids]]}`; an input is `[id, "input", slot, index]`.
    pub fn to_json(&self) -> serde_json::Value {
        let ops: Vec<serde_json::Value> = self
            .ops
            .iter()
            .map(|&(i, op)| {
                let mut row = vec![serde_json::json!(i), serde_json::json!(op.name())];
                match op {
                    Op::Const(b) => row.push(serde_json::json!(f64::from_bits(b))),
                    Op::Input { slot, index } => {
                        row.extend([serde_json::json!(slot), serde_json::json!(index)])
                    }
                    Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => {
                        row.extend([serde_json::json!(a), serde_json::json!(b)])
                    }
                    Op::Neg(a) | Op::Sin(a) | Op::Cos(a) | Op::Sqrt(a) => {
                        row.push(serde_json::json!(a))
                    }
                }
                serde_json::Value::Array(row)
            })
            .collect();
        serde_json::json!({ "ops": ops, "outputs": self.outputs })
    }
}

fn untraceable(what: &str) -> ! {
    panic!(
        "flexmb-codegen: the traced formulation uses `{what}`, which the symbolic scalar cannot \
         trace (a branch on a value, or a function CasADi's emitter does not take); decide it \
         from the scene's structure, or skip it when `Scalar::TRACED`"
    )
}

impl fmt::Debug for Sym {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.value() {
            Some(v) => write!(f, "{v}"),
            None => write!(f, "n{}", self.0),
        }
    }
}

impl fmt::Display for Sym {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

impl PartialOrd for Sym {
    /// Defined between constants only: a comparison of traced values is a branch on a value.
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        match (self.value(), other.value()) {
            (Some(a), Some(b)) => a.partial_cmp(&b),
            _ => untraceable("a comparison"),
        }
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $assign:ident, $fa:ident, $imp:ident) => {
        impl std::ops::$tr for Sym {
            type Output = Sym;
            #[inline]
            fn $f(self, b: Sym) -> Sym {
                self.$imp(b)
            }
        }
        impl std::ops::$assign for Sym {
            #[inline]
            fn $fa(&mut self, b: Sym) {
                *self = self.$imp(b);
            }
        }
    };
}
binary!(Add, add, AddAssign, add_assign, add_);
binary!(Sub, sub, SubAssign, sub_assign, sub_);
binary!(Mul, mul, MulAssign, mul_assign, mul_);
binary!(Div, div, DivAssign, div_assign, div_);

impl std::ops::Rem for Sym {
    type Output = Sym;
    fn rem(self, _: Sym) -> Sym {
        untraceable("%")
    }
}
impl std::ops::RemAssign for Sym {
    fn rem_assign(&mut self, _: Sym) {
        untraceable("%")
    }
}
impl std::ops::Neg for Sym {
    type Output = Sym;
    #[inline]
    fn neg(self) -> Sym {
        self.neg_()
    }
}

impl num_traits::Zero for Sym {
    fn zero() -> Sym {
        Sym::constant(0.0)
    }
    fn is_zero(&self) -> bool {
        Sym::is_zero(self)
    }
}
impl num_traits::One for Sym {
    fn one() -> Sym {
        Sym::constant(1.0)
    }
}
impl num_traits::Num for Sym {
    type FromStrRadixErr = num_traits::ParseFloatError;
    fn from_str_radix(s: &str, radix: u32) -> Result<Sym, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Sym::constant)
    }
}
impl num_traits::FromPrimitive for Sym {
    fn from_i64(n: i64) -> Option<Sym> {
        Some(Sym::constant(n as f64))
    }
    fn from_u64(n: u64) -> Option<Sym> {
        Some(Sym::constant(n as f64))
    }
    fn from_f64(n: f64) -> Option<Sym> {
        Some(Sym::constant(n))
    }
}
impl num_traits::Signed for Sym {
    fn abs(&self) -> Sym {
        match self.value() {
            Some(v) => Sym::constant(v.abs()),
            None => untraceable("abs"),
        }
    }
    fn abs_sub(&self, _: &Sym) -> Sym {
        untraceable("abs_sub")
    }
    fn signum(&self) -> Sym {
        match self.value() {
            Some(v) => Sym::constant(v.signum()),
            None => untraceable("signum"),
        }
    }
    fn is_positive(&self) -> bool {
        *self > Sym::constant(0.0)
    }
    fn is_negative(&self) -> bool {
        *self < Sym::constant(0.0)
    }
}

impl approx::AbsDiffEq for Sym {
    type Epsilon = Sym;
    fn default_epsilon() -> Sym {
        Sym::constant(f64::EPSILON)
    }
    fn abs_diff_eq(&self, other: &Sym, e: Sym) -> bool {
        if self == other {
            return true;
        }
        match (self.value(), other.value(), e.value()) {
            (Some(a), Some(b), Some(e)) => (a - b).abs() <= e,
            _ => untraceable("an approximate comparison"),
        }
    }
}
impl approx::RelativeEq for Sym {
    fn default_max_relative() -> Sym {
        Sym::constant(f64::EPSILON)
    }
    fn relative_eq(&self, other: &Sym, e: Sym, _: Sym) -> bool {
        approx::AbsDiffEq::abs_diff_eq(self, other, e)
    }
}
impl approx::UlpsEq for Sym {
    fn default_max_ulps() -> u32 {
        4
    }
    fn ulps_eq(&self, other: &Sym, e: Sym, _: u32) -> bool {
        approx::AbsDiffEq::abs_diff_eq(self, other, e)
    }
}

impl simba::simd::SimdValue for Sym {
    type Element = Sym;
    type SimdBool = bool;
    const LANES: usize = 1;
    fn splat(val: Sym) -> Sym {
        val
    }
    fn extract(&self, _: usize) -> Sym {
        *self
    }
    unsafe fn extract_unchecked(&self, _: usize) -> Sym {
        *self
    }
    fn replace(&mut self, _: usize, val: Sym) {
        *self = val
    }
    unsafe fn replace_unchecked(&mut self, _: usize, val: Sym) {
        *self = val
    }
    fn select(self, cond: bool, other: Sym) -> Sym {
        if cond {
            self
        } else {
            other
        }
    }
}

impl simba::scalar::Field for Sym {}

impl simba::scalar::SubsetOf<Sym> for Sym {
    fn to_superset(&self) -> Sym {
        *self
    }
    fn from_superset_unchecked(element: &Sym) -> Sym {
        *element
    }
    fn is_in_subset(_: &Sym) -> bool {
        true
    }
}
impl simba::scalar::SupersetOf<f64> for Sym {
    fn is_in_subset(&self) -> bool {
        self.value().is_some()
    }
    fn to_subset_unchecked(&self) -> f64 {
        self.value()
            .unwrap_or_else(|| untraceable("a conversion to f64"))
    }
    fn from_subset(element: &f64) -> Sym {
        Sym::constant(*element)
    }
}
impl simba::scalar::SupersetOf<f32> for Sym {
    fn is_in_subset(&self) -> bool {
        self.value().is_some()
    }
    fn to_subset_unchecked(&self) -> f32 {
        self.value()
            .unwrap_or_else(|| untraceable("a conversion to f32")) as f32
    }
    fn from_subset(element: &f32) -> Sym {
        Sym::constant(f64::from(*element))
    }
}

/// The functions of `f64` over a constant; `untraceable` over a traced value.
macro_rules! constant_only {
    ($($f:ident),*) => {$(
        fn $f(self) -> Sym {
            match self.value() {
                Some(v) => Sym::constant(v.$f()),
                None => untraceable(stringify!($f)),
            }
        }
    )*};
}

impl simba::scalar::ComplexField for Sym {
    type RealField = Sym;
    fn from_real(re: Sym) -> Sym {
        re
    }
    fn real(self) -> Sym {
        self
    }
    fn imaginary(self) -> Sym {
        Sym::constant(0.0)
    }
    fn modulus(self) -> Sym {
        num_traits::Signed::abs(&self)
    }
    fn modulus_squared(self) -> Sym {
        self * self
    }
    fn argument(self) -> Sym {
        untraceable("argument")
    }
    fn norm1(self) -> Sym {
        num_traits::Signed::abs(&self)
    }
    fn scale(self, factor: Sym) -> Sym {
        self * factor
    }
    fn unscale(self, factor: Sym) -> Sym {
        self / factor
    }
    constant_only!(floor, ceil, round, trunc, fract, tan, asin, acos, atan, sinh, cosh, tanh);
    constant_only!(asinh, acosh, atanh, log2, log10, ln, ln_1p, exp, exp2, exp_m1, cbrt);
    fn mul_add(self, a: Sym, b: Sym) -> Sym {
        self * a + b
    }
    fn abs(self) -> Sym {
        num_traits::Signed::abs(&self)
    }
    fn hypot(self, other: Sym) -> Sym {
        (self * self + other * other).sqrt()
    }
    fn recip(self) -> Sym {
        Sym::constant(1.0) / self
    }
    fn conjugate(self) -> Sym {
        self
    }
    fn sin(self) -> Sym {
        self.unary(f64::sin, Op::Sin)
    }
    fn cos(self) -> Sym {
        self.unary(f64::cos, Op::Cos)
    }
    fn sin_cos(self) -> (Sym, Sym) {
        (self.sin(), self.cos())
    }
    fn log(self, _: Sym) -> Sym {
        untraceable("log")
    }
    fn sqrt(self) -> Sym {
        self.unary(f64::sqrt, Op::Sqrt)
    }
    fn powi(self, n: i32) -> Sym {
        match n {
            0 => Sym::constant(1.0),
            1 => self,
            2 => self * self,
            -1 => self.recip(),
            _ => match self.value() {
                Some(v) => Sym::constant(v.powi(n)),
                None => untraceable("powi"),
            },
        }
    }
    fn powf(self, _: Sym) -> Sym {
        untraceable("powf")
    }
    fn powc(self, _: Sym) -> Sym {
        untraceable("powc")
    }
    fn is_finite(&self) -> bool {
        self.value().is_none_or(f64::is_finite)
    }
    fn try_sqrt(self) -> Option<Sym> {
        Some(self.sqrt())
    }
}

impl simba::scalar::RealField for Sym {
    fn is_sign_positive(&self) -> bool {
        *self >= Sym::constant(0.0)
    }
    fn is_sign_negative(&self) -> bool {
        *self < Sym::constant(0.0)
    }
    fn copysign(self, _: Sym) -> Sym {
        untraceable("copysign")
    }
    fn max(self, other: Sym) -> Sym {
        if self >= other {
            self
        } else {
            other
        }
    }
    fn min(self, other: Sym) -> Sym {
        if self <= other {
            self
        } else {
            other
        }
    }
    fn clamp(self, lo: Sym, hi: Sym) -> Sym {
        self.max(lo).min(hi)
    }
    fn atan2(self, _: Sym) -> Sym {
        untraceable("atan2")
    }
    fn min_value() -> Option<Sym> {
        Some(Sym::constant(f64::MIN))
    }
    fn max_value() -> Option<Sym> {
        Some(Sym::constant(f64::MAX))
    }
    fn pi() -> Sym {
        Sym::constant(std::f64::consts::PI)
    }
    fn two_pi() -> Sym {
        Sym::constant(std::f64::consts::TAU)
    }
    fn frac_pi_2() -> Sym {
        Sym::constant(std::f64::consts::FRAC_PI_2)
    }
    fn frac_pi_3() -> Sym {
        Sym::constant(std::f64::consts::FRAC_PI_3)
    }
    fn frac_pi_4() -> Sym {
        Sym::constant(std::f64::consts::FRAC_PI_4)
    }
    fn frac_pi_6() -> Sym {
        Sym::constant(std::f64::consts::FRAC_PI_6)
    }
    fn frac_pi_8() -> Sym {
        Sym::constant(std::f64::consts::FRAC_PI_8)
    }
    fn frac_1_pi() -> Sym {
        Sym::constant(std::f64::consts::FRAC_1_PI)
    }
    fn frac_2_pi() -> Sym {
        Sym::constant(std::f64::consts::FRAC_2_PI)
    }
    fn frac_2_sqrt_pi() -> Sym {
        Sym::constant(std::f64::consts::FRAC_2_SQRT_PI)
    }
    fn e() -> Sym {
        Sym::constant(std::f64::consts::E)
    }
    fn log2_e() -> Sym {
        Sym::constant(std::f64::consts::LOG2_E)
    }
    fn log10_e() -> Sym {
        Sym::constant(std::f64::consts::LOG10_E)
    }
    fn ln_2() -> Sym {
        Sym::constant(std::f64::consts::LN_2)
    }
    fn ln_10() -> Sym {
        Sym::constant(std::f64::consts::LN_10)
    }
}

impl Scalar for Sym {
    const DUAL: bool = false;
    const TRACED: bool = true;
    fn c(v: f64) -> Sym {
        Sym::constant(v)
    }
    fn re(&self) -> f64 {
        self.value()
            .unwrap_or_else(|| untraceable("the value of a traced scalar"))
    }
}

/// The model's numbers of a traced formulation are `Sym` themselves (parameters, or the
/// constant 0 where the model's number is exactly 0).
impl Lift<Sym> for Sym {
    #[inline]
    fn num(n: Sym) -> Sym {
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{ComplexField, Matrix3, Vector3};

    #[test]
    fn constants_fold_and_nodes_are_shared() {
        let _t = Trace::begin();
        let x = Sym::input(0, 0);
        let y = Sym::input(0, 1);
        assert_eq!(x + y, y + x, "commutative operations are one node");
        assert_eq!(x * Sym::c(0.0), Sym::c(0.0));
        assert_eq!(x * Sym::c(1.0) + Sym::c(0.0), x);
        assert_eq!(x - x, Sym::c(0.0));
        assert_eq!(-(-x), x);
        assert_eq!(Sym::c(2.0) * Sym::c(3.5), Sym::c(7.0));
        assert_eq!(x.sin(), x.sin());
        assert_eq!(Sym::c(0.0).cos(), Sym::c(1.0));
    }

    #[test]
    fn a_traced_matrix_product_evaluates_as_f64() {
        let t = Trace::begin();
        let a = Matrix3::from_fn(|i, j| Sym::input(0, 3 * i + j));
        let v = Vector3::from_fn(|i, _| Sym::input(1, i));
        let w = (a * v).cross(&v) + a.transpose() * v * Sym::c(2.0);
        let traced = t.finish(&[w.iter().copied().collect()]);
        let av: Vec<f64> = (0..9).map(|k| (k as f64 - 3.7) * 0.3).collect();
        let vv = [0.4, -1.1, 2.3];
        let af = Matrix3::from_fn(|i, j| av[3 * i + j]);
        let vf = Vector3::from_column_slice(&vv);
        let wf = (af * vf).cross(&vf) + af.transpose() * vf * 2.0;
        let got = traced.eval(&[&av, &vv]);
        for i in 0..3 {
            assert!((got[0][i] - wf[i]).abs() <= 1e-14 * wf[i].abs().max(1.0));
        }
    }

    #[test]
    #[should_panic(expected = "cannot trace")]
    fn a_branch_on_a_traced_value_is_refused() {
        let _t = Trace::begin();
        let _ = Sym::input(0, 0) < Sym::c(1.0);
    }
}
