//! Rust source from CasADi instruction lists: one straight-line function per CasADi `Function`,
//! in static single assignment form (CasADi reuses its work slots; every instruction here gets a
//! fresh `let`, which is what LLVM optimizes best), plus the module's size constants, and the
//! straight-line LDL^T solve of a projected mass matrix for its sparsity pattern ([`ldlt_solve`]).
//!
//! The emitted code uses `core` and `flexmb_core` only (elementary functions through the shim
//! `flexmb_core::math`, imported as `m`), so it compiles in a `#![no_std]` crate.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;
use serde_json::Value;

use crate::CodegenError;

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

pub fn number(v: f64) -> TokenStream {
    // NOTE: `Literal::f64_unsuffixed` prints the shortest representation that round-trips.
    let lit = Literal::f64_unsuffixed(v.abs());
    if v.is_sign_negative() {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

/// An index literal without the `usize` suffix quote would give it.
pub fn index(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

fn bad(what: impl Into<String>) -> CodegenError {
    CodegenError::Script(what.into())
}

/// Whether the compiler may inline a generated function into its callers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inline {
    /// `#[inline(never)]`: one copy (the large functions; their callers go through the
    /// runtime's function pointers anyway).
    Never,
    /// `#[inline(always)]`: a function that a fused generated function calls (a system and its
    /// solve, inlined into its `<function>_rate`, for example `eq57_zero_order_rate`), so that
    /// the compiler folds the mass matrix's constant entries into the factorization and keeps
    /// both in registers. The function pointers in the spec still get a standalone copy.
    Always,
}

impl Inline {
    fn attribute(self) -> TokenStream {
        match self {
            Inline::Never => quote!(#[inline(never)]),
            Inline::Always => quote!(#[inline(always)]),
        }
    }
}

/// Emits one function `name(inputs.., outputs..)` from the JSON of `expand.py::instructions`.
/// Inputs are `&[f64; N]`, outputs `&mut [f64; N]` with the given size constants (`&[f64]`,
/// `&mut [f64]` for an empty size). Never inlined: see [`function_inlined`].
pub fn function(
    f: &Value,
    doc: &str,
    input_sizes: &[TokenStream],
    output_sizes: &[TokenStream],
) -> Result<TokenStream, CodegenError> {
    function_inlined(f, doc, input_sizes, output_sizes, Inline::Never)
}

/// [`function`] with the inlining `inline`.
pub fn function_inlined(
    f: &Value,
    doc: &str,
    input_sizes: &[TokenStream],
    output_sizes: &[TokenStream],
    inline: Inline,
) -> Result<TokenStream, CodegenError> {
    let name = ident(
        f["name"]
            .as_str()
            .ok_or_else(|| bad("function without a name"))?,
    );
    let inputs: Vec<Ident> = f["inputs"]
        .as_array()
        .ok_or_else(|| bad("no inputs"))?
        .iter()
        .map(|i| ident(i["name"].as_str().unwrap_or("input")))
        .collect();
    let outputs = f["outputs"].as_array().ok_or_else(|| bad("no outputs"))?;
    let out_names: Vec<Ident> = outputs
        .iter()
        .map(|o| ident(o["name"].as_str().unwrap_or("output")))
        .collect();
    let rows: Vec<Vec<usize>> = outputs
        .iter()
        .map(|o| {
            o["rows"]
                .as_array()
                .map(|r| {
                    r.iter()
                        .filter_map(Value::as_u64)
                        .map(|v| v as usize)
                        .collect()
                })
                .unwrap_or_default()
        })
        .collect();
    let mut body = Vec::new();
    // Output entries that are structurally zero in this scene.
    for (k, o) in outputs.iter().enumerate() {
        let size = o["size"].as_u64().unwrap_or(0) as usize;
        let out = &out_names[k];
        let mut written = vec![false; size];
        for &r in &rows[k] {
            written[r] = true;
        }
        for (r, _) in written.iter().enumerate().filter(|(_, w)| !**w) {
            let r = index(r);
            body.push(quote!(#out[#r] = 0.0;));
        }
    }
    let ops = f["ops"].as_array().ok_or_else(|| bad("no ops"))?;
    let angles = batched_angles(ops, &inputs);
    if let Some(batch) = &angles {
        let args = batch.args.iter();
        let pad = (batch.args.len()..batch.lanes).map(|_| quote!(0.0));
        body.push(quote!(let (sn, cs) = m::sin_cos_n([#(#args,)* #(#pad,)*]);));
    }
    let mut slot: Vec<Option<Ident>> = Vec::new();
    let mut count = 0usize;
    for (k, op) in ops.iter().enumerate() {
        let a = op.as_array().ok_or_else(|| bad("bad op"))?;
        let code = a[0].as_str().unwrap_or("");
        let us = |i: usize| a.get(i).and_then(Value::as_u64).unwrap_or(0) as usize;
        let get = |slot: &Vec<Option<Ident>>, i: usize| -> Result<Ident, CodegenError> {
            slot.get(us(i))
                .cloned()
                .flatten()
                .ok_or_else(|| bad(format!("instruction {k} reads an unset work slot")))
        };
        if code == "output" {
            let src = get(&slot, 1)?;
            let out = &out_names[us(2)];
            let row = index(rows[us(2)][us(3)]);
            body.push(quote!(#out[#row] = #src;));
            continue;
        }
        let dst = us(1);
        let w = ident(&format!("w{k}"));
        let expr = match code {
            "const" => number(a[2].as_f64().unwrap_or(0.0)),
            "input" => {
                let inp = &inputs[us(2)];
                let nz = index(us(3));
                quote!(#inp[#nz])
            }
            _ => {
                count += 1;
                let x = get(&slot, 2)?;
                let y = || get(&slot, 3);
                match code {
                    "assign" => quote!(#x),
                    "add" => {
                        let y = y()?;
                        quote!(#x + #y)
                    }
                    "sub" => {
                        let y = y()?;
                        quote!(#x - #y)
                    }
                    "mul" => {
                        let y = y()?;
                        quote!(#x * #y)
                    }
                    "div" => {
                        let y = y()?;
                        quote!(#x / #y)
                    }
                    "pow" => {
                        let y = y()?;
                        quote!(m::powf(#x, #y))
                    }
                    "min" => {
                        let y = y()?;
                        quote!(#x.min(#y))
                    }
                    "max" => {
                        let y = y()?;
                        quote!(#x.max(#y))
                    }
                    "neg" => quote!(-#x),
                    "sq" => quote!(#x * #x),
                    "twice" => quote!(2.0 * #x),
                    "inv" => quote!(1.0 / #x),
                    "sqrt" => quote!(m::sqrt(#x)),
                    "sin" | "cos" if angles.as_ref().is_some_and(|b| b.lane.contains_key(&k)) => {
                        let lane = index(angles.as_ref().map_or(0, |b| b.lane[&k]));
                        if code == "sin" {
                            quote!(sn[#lane])
                        } else {
                            quote!(cs[#lane])
                        }
                    }
                    "sin" => quote!(m::sin(#x)),
                    "cos" => quote!(m::cos(#x)),
                    "tan" => quote!(m::tan(#x)),
                    "exp" => quote!(m::exp(#x)),
                    "log" => quote!(m::ln(#x)),
                    "abs" => quote!(m::abs(#x)),
                    other => return Err(bad(format!("unsupported operation `{other}`"))),
                }
            }
        };
        body.push(quote!(let #w: f64 = #expr;));
        if slot.len() <= dst {
            slot.resize(dst + 1, None);
        }
        slot[dst] = Some(w);
    }
    // A slice input is cut once to the length its reads need, so that the reads with constant
    // indices below carry no bounds checks; an input no instruction reads is marked used.
    let mut prologue = Vec::new();
    for (slot, (inp, n)) in inputs.iter().zip(input_sizes).enumerate() {
        let len = ops
            .iter()
            .filter_map(Value::as_array)
            .filter(|a| a[0].as_str() == Some("input") && a[2].as_u64() == Some(slot as u64))
            .filter_map(|a| a[3].as_u64())
            .max()
            .map(|m| m as usize + 1);
        match len {
            None => prologue.push(quote!(let _ = #inp;)),
            Some(len) if n.is_empty() => {
                let len = index(len);
                prologue.push(quote!(let #inp = &#inp[..#len];));
            }
            Some(_) => {}
        }
    }
    let body: Vec<TokenStream> = prologue.into_iter().chain(body).collect();
    // An empty size: a slice (an input whose length is not one of the size constants).
    let params_in = inputs.iter().zip(input_sizes).map(|(i, n)| {
        if n.is_empty() {
            quote!(#i: &[f64])
        } else {
            quote!(#i: &[f64; #n])
        }
    });
    // An empty size: a slice (outputs whose length is a product of the size constants).
    let params_out = out_names.iter().zip(output_sizes).map(|(o, n)| {
        if n.is_empty() {
            quote!(#o: &mut [f64])
        } else {
            quote!(#o: &mut [f64; #n])
        }
    });
    let doc = match &angles {
        Some(b) => format!(
            "{doc} Straight-line code, {count} arithmetic operations; the sines and cosines of \
             its {} angles side by side in `m::sin_cos_n` (`sn`, `cs`).",
            b.args.len()
        ),
        None => format!("{doc} Straight-line code, {count} arithmetic operations."),
    };
    let math = ops.iter().any(|o| {
        matches!(
            o.get(0).and_then(Value::as_str),
            Some("pow" | "sqrt" | "sin" | "cos" | "tan" | "exp" | "log" | "abs")
        )
    });
    let import = math.then(|| {
        quote!(
            use flexmb_core::math as m;
        )
    });
    let inline = inline.attribute();
    Ok(quote! {
        #[doc = #doc]
        #inline
        pub fn #name(#(#params_in,)* #(#params_out,)*) {
            #import
            #(#body)*
        }
    })
}

/// The values the function [`function`] emits from `f` computes at `inputs` (one slice per
/// input): the same operations in the same order, so the same values bit for bit (Rust neither
/// reorders nor contracts floating-point operations). What the module's own constants
/// (`NONLINEAR_PARAMS`, ...) are computed with, so that they are what the generated `prepare`
/// computes from the model's numbers at run time.
pub fn evaluate(f: &Value, inputs: &[&[f64]]) -> Result<Vec<Vec<f64>>, CodegenError> {
    use flexmb_core::math as m;
    let outputs = f["outputs"].as_array().ok_or_else(|| bad("no outputs"))?;
    let mut out: Vec<Vec<f64>> = (outputs.iter())
        .map(|o| vec![0.0; o["size"].as_u64().unwrap_or(0) as usize])
        .collect();
    let rows: Vec<Vec<usize>> = (outputs.iter())
        .map(|o| {
            (o["rows"].as_array().into_iter().flatten())
                .filter_map(Value::as_u64)
                .map(|v| v as usize)
                .collect()
        })
        .collect();
    let mut slot: Vec<f64> = Vec::new();
    for (k, op) in f["ops"]
        .as_array()
        .ok_or_else(|| bad("no ops"))?
        .iter()
        .enumerate()
    {
        let a = op.as_array().ok_or_else(|| bad("bad op"))?;
        let us = |i: usize| a.get(i).and_then(Value::as_u64).unwrap_or(0) as usize;
        let get = |i: usize| -> Result<f64, CodegenError> {
            (slot.get(us(i)).copied())
                .ok_or_else(|| bad(format!("instruction {k} reads an unset work slot")))
        };
        let code = a[0].as_str().unwrap_or("");
        if code == "output" {
            let (o, r) = (us(2), us(3));
            out[o][rows[o][r]] = get(1)?;
            continue;
        }
        let v = match code {
            "const" => a[2].as_f64().unwrap_or(0.0),
            "input" => *(inputs.get(us(2)).and_then(|i| i.get(us(3))))
                .ok_or_else(|| bad(format!("instruction {k} reads past its input")))?,
            _ => {
                let x = get(2)?;
                let y = || get(3);
                match code {
                    "assign" => x,
                    "add" => x + y()?,
                    "sub" => x - y()?,
                    "mul" => x * y()?,
                    "div" => x / y()?,
                    "pow" => m::powf(x, y()?),
                    "min" => x.min(y()?),
                    "max" => x.max(y()?),
                    "neg" => -x,
                    "sq" => x * x,
                    "twice" => 2.0 * x,
                    "inv" => 1.0 / x,
                    "sqrt" => m::sqrt(x),
                    "sin" => m::sin(x),
                    "cos" => m::cos(x),
                    "tan" => m::tan(x),
                    "exp" => m::exp(x),
                    "log" => m::ln(x),
                    "abs" => m::abs(x),
                    other => return Err(bad(format!("unsupported operation `{other}`"))),
                }
            }
        };
        let dst = us(1);
        if slot.len() <= dst {
            slot.resize(dst + 1, f64::NAN);
        }
        slot[dst] = v;
    }
    Ok(out)
}

/// The angles of a function whose sines and cosines are taken side by side: the distinct input
/// entries that a `sin` or `cos` reads directly (for the scenes here, every body's angles
/// `theta`), in order of first use, and the lane of each such instruction.
struct Angles {
    /// `input[nz]` of each lane.
    args: Vec<TokenStream>,
    /// Lanes in the call, the rest zeros: 2 for two angles (one SSE2 register), else `args.len()`
    /// rounded up to a multiple of 4 (one AVX2 register).
    lanes: usize,
    /// Instruction index -> lane.
    lane: std::collections::HashMap<usize, usize>,
}

/// [`Angles`] of `ops`, or `None` for fewer than two angles (one angle's `sin` and `cos` already
/// share their reduction in `m::sin_cos`). Follows CasADi's work slots: a `sin` / `cos` whose
/// argument slot was last written by an `input` instruction reads that input entry.
fn batched_angles(ops: &[Value], inputs: &[Ident]) -> Option<Angles> {
    let mut holds: Vec<Option<(usize, usize)>> = Vec::new();
    let mut found: Vec<(usize, usize)> = Vec::new();
    let mut lane = std::collections::HashMap::new();
    for (k, op) in ops.iter().enumerate() {
        let a = op.as_array()?;
        let code = a[0].as_str().unwrap_or("");
        let us = |i: usize| a.get(i).and_then(Value::as_u64).unwrap_or(0) as usize;
        if code == "output" {
            continue;
        }
        if code == "sin" || code == "cos" {
            if let Some(Some(src)) = holds.get(us(2)) {
                let i = found.iter().position(|f| f == src).unwrap_or_else(|| {
                    found.push(*src);
                    found.len() - 1
                });
                lane.insert(k, i);
            }
        }
        let dst = us(1);
        if holds.len() <= dst {
            holds.resize(dst + 1, None);
        }
        holds[dst] = (code == "input").then(|| (us(2), us(3)));
    }
    if found.len() < 2 {
        return None;
    }
    let args = found
        .iter()
        .map(|&(i, nz)| {
            let (inp, nz) = (inputs.get(i)?, index(nz));
            Some(quote!(#inp[#nz]))
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Angles {
        lanes: if found.len() == 2 {
            2
        } else {
            found.len().div_ceil(4) * 4
        },
        args,
        lane,
    })
}

/// Number of arithmetic operations (instructions other than inputs, outputs and constants).
pub fn operation_count(f: &Value) -> usize {
    f["ops"].as_array().map_or(0, |ops| {
        ops.iter()
            .filter(|o| {
                !matches!(
                    o.get(0).and_then(Value::as_str),
                    Some("input" | "output" | "const")
                )
            })
            .count()
    })
}

/// The entries of input `input` that the function reads (sorted): a held-at-zero state entry is
/// absent.
pub fn input_reads(f: &Value, input: u64) -> Vec<usize> {
    let mut v: Vec<usize> = f["ops"].as_array().map_or(Vec::new(), |ops| {
        ops.iter()
            .filter_map(Value::as_array)
            .filter(|o| o.first().and_then(Value::as_str) == Some("input"))
            .filter(|o| o.get(2).and_then(Value::as_u64) == Some(input))
            .filter_map(|o| o.get(3).and_then(Value::as_u64))
            .map(|i| i as usize)
            .collect()
    });
    v.sort_unstable();
    v.dedup();
    v
}

/// Largest projected system solved by straight-line code; a larger one calls the packed
/// Cholesky loop of `flexmb_core` (the straight-line factor grows like `n^3 / 6` statements).
pub const STRAIGHT_LINE_SOLVE_MAX: usize = 32;

/// Sum of `terms` as a balanced tree (short dependency chains: the terms are independent).
fn tree_sum(terms: &[TokenStream]) -> TokenStream {
    match terms {
        [] => quote!(0.0),
        [t] => t.clone(),
        _ => {
            let (a, b) = terms.split_at(terms.len() / 2);
            let (a, b) = (tree_sum(a), tree_sum(b));
            quote!((#a + #b))
        }
    }
}

/// The structural pattern of a symmetric `n` x `n` matrix from the row-packed nonzero entries
/// `nonzeros` of its lower triangle (`k = i (i + 1) / 2 + j`, `j <= i`): bit `j` of `adj[i]` is
/// set when `a_ij` (`i != j`) may be nonzero, both ways. Entries beyond the triangle are ignored.
pub fn symmetric_pattern(n: usize, nonzeros: &[usize]) -> Vec<u64> {
    assert!(n <= 64, "a pattern of dim {n} does not fit a 64-bit mask");
    let mut adj = vec![0u64; n];
    for &k in nonzeros {
        // Row i: the largest i with i (i + 1) / 2 <= k.
        let Some(i) = (0..n).rev().find(|&i| i * (i + 1) / 2 <= k) else {
            continue;
        };
        let j = k - i * (i + 1) / 2;
        if j < i {
            adj[i] |= 1 << j;
            adj[j] |= 1 << i;
        }
    }
    adj
}

/// The symbolic LDL^T of a pattern in an elimination order: what [`ldlt_solve`] emits.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Symbolic {
    /// `order[p]`: the original coordinate eliminated `p`-th.
    pub order: Vec<usize>,
    /// `rows[p]`, bit `q` (`q < p`): `L_pq` of the permuted matrix `P A P^T` is structurally
    /// nonzero (an entry of `A` or fill).
    pub rows: Vec<u64>,
    /// Off-diagonal entries of `L` that are zero in `A` (fill).
    pub fill: usize,
    /// Multiplications, additions and subtractions of the factorization and both triangular
    /// solves as [`ldlt_solve`] emits them (divisions apart: one per row).
    pub ops: usize,
}

impl Symbolic {
    /// Off-diagonal entries of `L` (the pattern's own with the fill).
    pub fn entries(&self) -> usize {
        self.rows.iter().map(|r| r.count_ones() as usize).sum()
    }
}

/// The symbolic LDL^T of the pattern `adj` ([`symmetric_pattern`]) eliminated in `order` (a
/// permutation of `0..n`): `L_pq != 0` if `a_pq != 0` or `L_pk L_qk != 0` for some `k < q`.
pub fn symbolic(adj: &[u64], order: &[usize]) -> Symbolic {
    let n = order.len();
    let below = |q: usize| (1u64 << q) - 1;
    let mut rows = vec![0u64; n];
    let mut fill = 0;
    for p in 0..n {
        for q in 0..p {
            if adj[order[p]] >> order[q] & 1 == 1 {
                rows[p] |= 1 << q;
            } else if rows[p] & rows[q] & below(q) != 0 {
                rows[p] |= 1 << q;
                fill += 1;
            }
        }
    }
    // Per entry L_pq: one multiplication and one subtraction per common earlier column (w_pq),
    // one multiplication (l_pq = w_pq / d_q), and for d_p, the forward and the backward solve
    // two operations each; per row the scaling y_p = z_p / d_p.
    let mut ops = n;
    for p in 0..n {
        for q in (0..p).filter(|&q| rows[p] >> q & 1 == 1) {
            let common = (rows[p] & rows[q] & below(q)).count_ones() as usize;
            ops += 2 * common + 1 + 6;
        }
    }
    Symbolic {
        order: order.to_vec(),
        rows,
        fill,
        ops,
    }
}

/// A greedy elimination order of the pattern `adj` ([`symmetric_pattern`]): at each step the
/// coordinate with the smallest `score(its neighbours, the elimination graph)` (ties: the lowest
/// index), whose neighbours then become a clique (the fill).
fn greedy_order(adj: &[u64], score: impl Fn(u64, &[u64]) -> (u32, u32)) -> Vec<usize> {
    let n = adj.len();
    let mut graph = adj.to_vec();
    let mut alive: u64 = if n == 64 { !0 } else { (1 << n) - 1 };
    let mut order = Vec::with_capacity(n);
    while alive != 0 {
        let v = (0..n)
            .filter(|&v| alive >> v & 1 == 1)
            .min_by_key(|&v| (score(graph[v] & alive, &graph), v))
            .unwrap_or(0);
        alive &= !(1 << v);
        let nbrs = graph[v] & alive;
        for u in (0..n).filter(|&u| nbrs >> u & 1 == 1) {
            graph[u] |= nbrs & !(1 << u);
        }
        order.push(v);
    }
    order
}

/// A minimum-degree elimination order of the pattern `adj` ([`symmetric_pattern`]): at each
/// step the coordinate with the fewest neighbours in the elimination graph (ties: the lowest
/// index). On a tree of bodies it eliminates the leaves' coordinates before the coordinates
/// they hang on, which gives no fill between siblings (Featherstone, "Efficient factorization
/// of the joint-space inertia matrix", 2005).
pub fn minimum_degree_order(adj: &[u64]) -> Vec<usize> {
    greedy_order(adj, |nbrs, _| (nbrs.count_ones(), 0))
}

/// A minimum-fill (minimum-deficiency) elimination order of the pattern `adj`: at each step
/// the coordinate whose elimination adds the fewest fill entries (ties: the fewest neighbours,
/// then the lowest index). Better than minimum degree when a low-degree coordinate's
/// neighbours are not coupled (the three-beam nonlinear system: the hub's coordinates couple
/// to fewer others than a beam's modes, and eliminating them first fills).
pub fn minimum_fill_order(adj: &[u64]) -> Vec<usize> {
    greedy_order(adj, |nbrs, graph| {
        let missing = (0..graph.len())
            .filter(|&u| nbrs >> u & 1 == 1)
            .map(|u| (nbrs & !(1 << u) & !graph[u]).count_ones())
            .sum::<u32>()
            / 2;
        (missing, nbrs.count_ones())
    })
}

/// The elimination order [`ldlt_solve`] uses for `n` coordinates with the packed nonzeros
/// `nonzeros` (its symbolic factorization and the name of the heuristic), and the symbolic
/// factorization of the given order `0..n`: of the given, the minimum-degree
/// ([`minimum_degree_order`]) and the minimum-fill ([`minimum_fill_order`]) orders, the one
/// with the fewest operations (then the least fill; then in that list's order).
pub fn elimination_order(n: usize, nonzeros: &[usize]) -> (Symbolic, &'static str, Symbolic) {
    let adj = symmetric_pattern(n, nonzeros);
    let given = symbolic(&adj, &(0..n).collect::<Vec<_>>());
    let candidates = [
        (given.clone(), "given"),
        (
            symbolic(&adj, &minimum_degree_order(&adj)),
            "minimum-degree",
        ),
        (symbolic(&adj, &minimum_fill_order(&adj)), "minimum-fill"),
    ];
    let (chosen, how) = candidates
        .into_iter()
        .reduce(|best, c| {
            if (c.0.ops, c.0.fill) < (best.0.ops, best.0.fill) {
                c
            } else {
                best
            }
        })
        .unwrap_or((given.clone(), "given"));
    (chosen, how, given)
}

/// The solve `name(mass, rhs)` of an `n`-dimensional projected system whose packed lower
/// triangle has the (row-packed) nonzero entries `nonzeros`: for `n <= STRAIGHT_LINE_SOLVE_MAX`
/// a straight-line LDL^T (`P A P^T = L D L^T`, `L` unit lower triangular) on the scene's
/// pattern and its fill, without square roots and with one division per row, in the
/// fill-reducing elimination order `P` of [`elimination_order`] (the given order when no
/// heuristic's takes fewer operations), fixed here: the code reads
/// `mass` and `rhs` at the permuted indices and writes the solution back to `rhs` in the
/// original order, so the order costs nothing at run time. Otherwise the packed Cholesky loop.
/// `Err(i)`: the pivot of the ORIGINAL coordinate `i` (row `i` of `rhs`) is not positive (`A`
/// is not positive definite); with a reordering, the first failing pivot in the elimination
/// order. `inline`: see [`Inline`].
#[allow(clippy::needless_range_loop)] // p indexes the order, the names and the pattern alike
pub fn ldlt_solve(
    name: &str,
    n: usize,
    nonzeros: &[usize],
    tri: &TokenStream,
    free: &TokenStream,
    inline: Inline,
) -> TokenStream {
    let fname = ident(name);
    if n > STRAIGHT_LINE_SOLVE_MAX {
        let doc = format!(
            "Solves the projected system (dim {n}, above the straight-line limit \
             {STRAIGHT_LINE_SOLVE_MAX}) by the packed Cholesky loop of `flexmb_core`."
        );
        return quote! {
            #[doc = #doc]
            pub fn #fname(mass: &mut [f64; #tri], rhs: &mut [f64; #free]) -> Result<(), usize> {
                flexmb_core::linalg::cholesky_solve_packed_inplace(mass, rhs)
            }
        };
    }
    let (sym, heuristic, given) = elimination_order(n, nonzeros);
    let order = &sym.order;
    // In the permuted matrix: L_pq structurally nonzero; names carry the original indices.
    let nz = |p: usize, q: usize| sym.rows[p] >> q & 1 == 1;
    let packed = |i: usize, j: usize| {
        let (i, j) = (i.max(j), i.min(j));
        i * (i + 1) / 2 + j
    };
    let (l, w) = (
        |p: usize, q: usize| ident(&format!("l{}_{}", order[p], order[q])),
        |p: usize, q: usize| ident(&format!("w{}_{}", order[p], order[q])),
    );
    let (inv, y) = (
        |p: usize| ident(&format!("inv_d{}", order[p])),
        |p: usize| ident(&format!("y{}", order[p])),
    );
    let a = |p: usize, q: usize| {
        let k = packed(order[p], order[q]);
        if (p == q || nz(p, q)) && nonzeros.binary_search(&k).is_ok() {
            let k = index(k);
            quote!(mass[#k])
        } else {
            quote!(0.0)
        }
    };
    let mut body = Vec::new();
    for p in 0..n {
        // w_pq = a_pq - sum_k w_pk l_qk (= l_pq d_q), l_pq = w_pq / d_q
        for q in (0..p).filter(|&q| nz(p, q)) {
            let terms: Vec<_> = (0..q)
                .filter(|&k| nz(p, k) && nz(q, k))
                .map(|k| {
                    let (wpk, lqk) = (w(p, k), l(q, k));
                    quote!(#wpk * #lqk)
                })
                .collect();
            let (apq, wpq, lpq, invq) = (a(p, q), w(p, q), l(p, q), inv(q));
            let e = if terms.is_empty() {
                apq
            } else if apq.to_string() == "0.0" {
                // A fill entry.
                let s = tree_sum(&terms);
                quote!(-#s)
            } else {
                let s = tree_sum(&terms);
                quote!(#apq - #s)
            };
            body.push(quote!(let #wpq = #e;));
            body.push(quote!(let #lpq = #wpq * #invq;));
        }
        // d_p = a_pp - sum_k w_pk l_pk
        let terms: Vec<_> = (0..p)
            .filter(|&k| nz(p, k))
            .map(|k| {
                let (wpk, lpk) = (w(p, k), l(p, k));
                quote!(#wpk * #lpk)
            })
            .collect();
        let (app, d, invp, row) = (
            a(p, p),
            ident(&format!("d{}", order[p])),
            inv(p),
            index(order[p]),
        );
        let e = if terms.is_empty() {
            app
        } else {
            let s = tree_sum(&terms);
            quote!(#app - #s)
        };
        body.push(quote! {
            let #d = #e;
            if !(#d > 0.0 && #d.is_finite()) {
                return Err(#row);
            }
            let #invp = 1.0 / #d;
        });
    }
    // L z = P b (forward), y = D^-1 z, L^T P x = y (backward).
    let z = |p: usize| ident(&format!("z{}", order[p]));
    let x = |p: usize| ident(&format!("x{}", order[p]));
    for p in 0..n {
        let row = index(order[p]);
        let terms: Vec<_> = (0..p)
            .filter(|&k| nz(p, k))
            .map(|k| {
                let (lpk, zk) = (l(p, k), z(k));
                quote!(#lpk * #zk)
            })
            .collect();
        let zp = z(p);
        let e = if terms.is_empty() {
            quote!(rhs[#row])
        } else {
            let s = tree_sum(&terms);
            quote!(rhs[#row] - #s)
        };
        let (yp, invp) = (y(p), inv(p));
        body.push(quote!(let #zp = #e; let #yp = #zp * #invp;));
    }
    for p in (0..n).rev() {
        let row = index(order[p]);
        let terms: Vec<_> = (p + 1..n)
            .filter(|&k| nz(k, p))
            .map(|k| {
                let (lkp, xk) = (l(k, p), x(k));
                quote!(#lkp * #xk)
            })
            .collect();
        let (xp, yp) = (x(p), y(p));
        let e = if terms.is_empty() {
            quote!(#yp)
        } else {
            let s = tree_sum(&terms);
            quote!(#yp - #s)
        };
        body.push(quote!(let #xp = #e; rhs[#row] = #xp;));
    }
    let how = if sym.order == given.order {
        "in the given order of the coordinates (a minimum-degree or minimum-fill order would not \
         take fewer operations)"
            .to_string()
    } else {
        format!(
            "in the {heuristic} elimination order {:?} of the coordinates (the given order: \
             {} entries of L, {} of them fill, {} multiplications and additions)",
            sym.order,
            given.entries(),
            given.fill,
            given.ops
        )
    };
    let doc = format!(
        "Solves the projected system (dim {n}) in place: `rhs` <- `A^-1 rhs` for the packed \
         lower triangle `A` in `mass` (left unchanged), by a straight-line LDL^T on this scene's \
         pattern {how}: {} off-diagonal entries of L, {} of them fill, {} multiplications and \
         additions, {n} divisions, no square root. `Err(i)`: the pivot `d_i` of coordinate `i` \
         (row `i` of `rhs`, in the given order) is not positive.",
        sym.entries(),
        sym.fill,
        sym.ops,
    );
    let inline = inline.attribute();
    quote! {
        #[doc = #doc]
        #inline
        pub fn #fname(mass: &mut [f64; #tri], rhs: &mut [f64; #free]) -> Result<(), usize> {
            #(#body)*
            Ok(())
        }
    }
}

/// The solves of the fixture `codegen/fixtures/ldlt_patterns.rs` (the patterns of
/// [`fixture_patterns`]) as one formatted source, compiled and checked against nalgebra by
/// `codegen/tests/ldlt_compiles.rs`.
pub fn ldlt_fixture_source() -> String {
    let items: Vec<TokenStream> = fixture_patterns()
        .iter()
        .map(|(name, n, nonzeros)| {
            let (tri, free) = (index(n * (n + 1) / 2), index(*n));
            ldlt_solve(
                name,
                *n,
                nonzeros,
                &quote!(#tri),
                &quote!(#free),
                Inline::Never,
            )
        })
        .collect();
    let file = syn::parse2::<syn::File>(quote!(#(#items)*)).expect("the emitted solves parse");
    format!(
        "// @generated by flexmb-codegen (emit::ldlt_fixture_source); do not edit: rewrite with\n\
         // FLEXMB_BLESS=1 cargo test --release -p flexmb-codegen --lib ldlt_fixture\n\n{}",
        prettyplease::unparse(&file)
    )
}

/// The packed nonzeros of a symmetric pattern given by its off-diagonal pairs `(i, j)`, with the
/// whole diagonal.
pub fn packed_nonzeros(n: usize, pairs: &[(usize, usize)]) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).map(|i| i * (i + 1) / 2 + i).collect();
    for &(i, j) in pairs {
        let (i, j) = (i.max(j), i.min(j));
        v.push(i * (i + 1) / 2 + j);
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// The fixture's patterns `(name, n, packed nonzeros)`: a tree (a dense root block 0..3 with
/// two dense child blocks 3..5 and 5..8 hung on it, not coupled to each other: the three-beam
/// scene's shape), an arrow (coordinate 0 coupled to all, the others only to themselves), a
/// dense matrix (kept in the given order), and the three-beam scene's nonlinear mass matrix
/// (models/three_beam.toml: the hub's 0..3, 5..9, beam 2's hinge 3 and modes 9..12, beam 3's
/// hinge 4 and modes 12..15; the hub's coordinates 0 and 1 not coupled to 5..9).
pub fn fixture_patterns() -> Vec<(&'static str, usize, Vec<usize>)> {
    let block = |r: std::ops::Range<usize>, c: std::ops::Range<usize>| {
        r.flat_map(move |i| c.clone().map(move |j| (i, j)))
            .filter(|(i, j)| i != j)
            .collect::<Vec<_>>()
    };
    let tree: Vec<_> = [block(0..3, 0..3), block(3..5, 0..5), block(5..8, 0..3)]
        .concat()
        .into_iter()
        .chain(block(5..8, 5..8))
        .collect();
    let arrow: Vec<_> = (1..6).map(|i| (i, 0)).collect();
    vec![
        ("ldlt_solve_tree", 8, packed_nonzeros(8, &tree)),
        ("ldlt_solve_arrow", 6, packed_nonzeros(6, &arrow)),
        (
            "ldlt_solve_dense",
            4,
            packed_nonzeros(4, &block(0..4, 0..4)),
        ),
        ("ldlt_solve_three_beam", 15, THREE_BEAM_NONLINEAR.to_vec()),
    ]
}

/// The packed nonzeros of the three-beam scene's nonlinear mass matrix (`eqs18_19_nonlinear`
/// of models/three_beam.toml, as generated on 2026-12-17).
const THREE_BEAM_NONLINEAR: [usize; 96] = [
    0, 2, 3, 5, 6, 7, 8, 9, 10, 11, 12, 14, 17, 18, 19, 20, 22, 23, 24, 25, 26, 27, 30, 31, 32, 33,
    34, 35, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 50, 51, 52, 53, 54, 55, 56, 57, 58, 60,
    61, 62, 63, 64, 65, 66, 67, 68, 69, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80, 82, 83, 84, 85, 86,
    90, 91, 92, 93, 95, 96, 97, 98, 99, 103, 104, 105, 106, 107, 109, 110, 111, 112, 113, 117, 118,
    119,
];

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // dense matrices indexed by row and column
mod tests {
    use super::*;

    fn pattern(name: &str) -> (usize, Vec<usize>) {
        let (_, n, nz) = fixture_patterns()
            .into_iter()
            .find(|p| p.0 == name)
            .unwrap();
        (n, nz)
    }

    /// `+`, `-` and `*` in the body of an emitted function (the signature has `->`).
    fn arithmetic_tokens(ts: TokenStream) -> usize {
        use proc_macro2::TokenTree;
        fn count(ts: TokenStream) -> usize {
            ts.into_iter()
                .map(|t| match t {
                    TokenTree::Group(g) => count(g.stream()),
                    TokenTree::Punct(p) => usize::from(matches!(p.as_char(), '+' | '-' | '*')),
                    _ => 0,
                })
                .sum()
        }
        let body = ts
            .into_iter()
            .filter_map(|t| match t {
                TokenTree::Group(g) if g.delimiter() == proc_macro2::Delimiter::Brace => Some(g),
                _ => None,
            })
            .last()
            .unwrap();
        count(body.stream())
    }

    /// Dense LDL^T of `P A P^T` (`order`), numerically: `L` row-major, `d`.
    fn dense_ldlt(a: &[Vec<f64>], order: &[usize]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = a.len();
        let b = |p: usize, q: usize| a[order[p]][order[q]];
        let (mut l, mut d) = (vec![vec![0.0; n]; n], vec![0.0; n]);
        for p in 0..n {
            for q in 0..p {
                let s: f64 = (0..q).map(|k| l[p][k] * l[q][k] * d[k]).sum();
                l[p][q] = (b(p, q) - s) / d[q];
            }
            d[p] = b(p, p) - (0..p).map(|k| l[p][k] * l[p][k] * d[k]).sum::<f64>();
        }
        (l, d)
    }

    /// A symmetric diagonally dominant matrix with exactly the pattern `nonzeros`.
    fn random_spd(n: usize, nonzeros: &[usize], seed: u64) -> Vec<Vec<f64>> {
        let mut s = seed;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 + 0.1
        };
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in 0..i {
                if nonzeros.contains(&(i * (i + 1) / 2 + j)) {
                    let v = next();
                    a[i][j] = v;
                    a[j][i] = v;
                }
            }
        }
        for i in 0..n {
            a[i][i] = 1.0 + a[i].iter().sum::<f64>();
        }
        a
    }

    #[test]
    fn the_arrow_is_eliminated_hub_last_without_fill() {
        let (n, nz) = pattern("ldlt_solve_arrow");
        let (sym, _, given) = elimination_order(n, &nz);
        // Hub first: its elimination couples all the others, (n - 1)(n - 2)/2 fill entries, and
        // L is full; hub last: L has only the hub's row.
        assert_eq!(given.fill, (n - 1) * (n - 2) / 2);
        assert_eq!(given.entries(), n * (n - 1) / 2);
        // The leaves 1..4 (degree 1); then 0 and 5 both have degree 1: the lower index.
        assert_eq!(sym.order, [1, 2, 3, 4, 0, 5]);
        assert_eq!((sym.fill, sym.entries()), (0, n - 1));
    }

    #[test]
    fn the_tree_is_eliminated_leaves_first_without_fill() {
        let (n, nz) = pattern("ldlt_solve_tree");
        let (sym, _, given) = elimination_order(n, &nz);
        // Root first: the two children's blocks fill in (2 x 3 entries). Minimum degree: the
        // smaller child first (its coordinates have degree 4), then the root's and the other
        // child's coordinates all have degree 5: the lower indices, the root's. No fill: the
        // root's elimination couples only coordinates coupled already.
        assert_eq!(given.fill, 2 * 3);
        assert_eq!(sym.order, [3, 4, 0, 1, 2, 5, 6, 7]);
        assert_eq!((sym.fill, sym.entries()), (0, 22));
        assert!(sym.ops < given.ops);
    }

    #[test]
    fn a_dense_matrix_keeps_the_given_order() {
        let (n, nz) = pattern("ldlt_solve_dense");
        let (sym, _, given) = elimination_order(n, &nz);
        assert_eq!(sym, given);
        assert_eq!(sym.order, [0, 1, 2, 3]);
        assert_eq!((sym.fill, sym.entries()), (0, 6));
    }

    #[test]
    fn the_three_beam_system_takes_the_minimum_fill_order() {
        let (n, nz) = pattern("ldlt_solve_three_beam");
        let adj = symmetric_pattern(n, &nz);
        let (sym, how, given) = elimination_order(n, &nz);
        let md = symbolic(&adj, &minimum_degree_order(&adj));
        // Siblings not coupled: beam 2's hinge and modes {3, 9, 10, 11} with beam 3's {4, 12,
        // 13, 14}; the hub's coordinates 0 and 1 have the lowest degree (9) but uncoupled
        // neighbours, so minimum degree eliminates them first and fills, as the given order.
        assert_eq!(adj[0].count_ones(), 9);
        assert_eq!(md.order[..2], [0, 1]);
        assert_eq!(how, "minimum-fill");
        assert!(sym.fill < md.fill.min(given.fill));
        assert!(sym.ops < md.ops.min(given.ops));
        // The leaves' coordinates before the hub's.
        assert_eq!(sym.order[..4], [3, 9, 10, 11]);
    }

    /// The symbolic pattern against a numeric dense factorization in the same order: every
    /// entry outside it is exactly zero, every entry in it nonzero for a generic matrix, and
    /// the operation count is the emitted code's.
    #[test]
    fn the_symbolic_pattern_is_the_numeric_one() {
        for (name, n, nz) in fixture_patterns() {
            let a = random_spd(n, &nz, 0x9e37_79b9_7f4a_7c15);
            for order in [
                elimination_order(n, &nz).0.order,
                (0..n).collect(),
                (0..n).rev().collect(),
            ] {
                let sym = symbolic(&symmetric_pattern(n, &nz), &order);
                let (l, _) = dense_ldlt(&a, &order);
                for p in 0..n {
                    for q in 0..p {
                        let structural = sym.rows[p] >> q & 1 == 1;
                        assert_eq!(l[p][q] != 0.0, structural, "{name} {order:?} L_{p}{q}");
                    }
                }
            }
            let sym = elimination_order(n, &nz).0;
            let tri = index(n * (n + 1) / 2);
            let code = ldlt_solve(name, n, &nz, &quote!(#tri), &quote!(#tri), Inline::Never);
            assert_eq!(arithmetic_tokens(code), sym.ops, "{name}");
        }
    }

    /// The committed fixture is what the emitter writes (`FLEXMB_BLESS=1` rewrites it).
    #[test]
    fn ldlt_fixture_matches_the_emitter() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/ldlt_patterns.rs");
        let source = ldlt_fixture_source();
        if std::env::var_os("FLEXMB_BLESS").is_some_and(|v| v == "1") {
            std::fs::write(&path, &source).unwrap();
            return;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == source,
            "{} differs from the emitter's output; if intended, run `FLEXMB_BLESS=1 cargo test \
             --release -p flexmb-codegen --lib ldlt_fixture` and review the diff",
            path.display()
        );
    }
}
