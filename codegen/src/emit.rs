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

fn num(v: f64) -> TokenStream {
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
    /// `#[inline(always)]`: a small function that a fused generated function calls (the
    /// zero-order system and its solve, inlined into `eq57_zero_order_rate`), so that the
    /// compiler folds the mass matrix's constant entries into the factorization and keeps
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
    let mut slot: Vec<Option<Ident>> = Vec::new();
    let ops = f["ops"].as_array().ok_or_else(|| bad("no ops"))?;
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
            "const" => num(a[2].as_f64().unwrap_or(0.0)),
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
    let doc = format!("{doc} Straight-line code, {count} arithmetic operations.");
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

/// The solve `name(mass, rhs)` of an `n`-dimensional projected system whose packed lower
/// triangle has the (row-packed) nonzero entries `nonzeros`: for `n <= STRAIGHT_LINE_SOLVE_MAX`
/// a straight-line LDL^T (`A = L D L^T`, `L` unit lower triangular) on the scene's pattern and
/// its fill, without square roots and with one division per row; otherwise the packed Cholesky
/// loop. `Err(i)`: the pivot `d_i` is not positive (`A` is not positive definite). `inline`: see
/// [`Inline`].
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
    let packed = |i: usize, j: usize| i * (i + 1) / 2 + j;
    // Pattern of L with its fill: L_ij != 0 if A_ij != 0 or L_ik L_jk != 0 for some k < j.
    let mut nz = vec![vec![false; n]; n];
    for &k in nonzeros {
        let i = (0..n).find(|&i| packed(i + 1, 0) > k).unwrap_or(n - 1);
        nz[i][k - packed(i, 0)] = true;
    }
    for i in 0..n {
        for j in 0..i {
            if !nz[i][j] {
                nz[i][j] = (0..j).any(|k| nz[i][k] && nz[j][k]);
            }
        }
    }
    let (l, w) = (
        |i: usize, j: usize| ident(&format!("l{i}_{j}")),
        |i: usize, j: usize| ident(&format!("w{i}_{j}")),
    );
    let (inv, y) = (
        |i: usize| ident(&format!("inv_d{i}")),
        |i: usize| ident(&format!("y{i}")),
    );
    let a = |i: usize, j: usize| {
        if nz[i][j] && nonzeros.binary_search(&packed(i, j)).is_ok() {
            let k = index(packed(i, j));
            quote!(mass[#k])
        } else {
            quote!(0.0)
        }
    };
    let mut body = Vec::new();
    let mut divisions = 0;
    for i in 0..n {
        // w_ij = a_ij - sum_k w_ik l_jk (= l_ij d_j), l_ij = w_ij / d_j
        for j in (0..i).filter(|&j| nz[i][j]) {
            let terms: Vec<_> = (0..j)
                .filter(|&k| nz[i][k] && nz[j][k])
                .map(|k| {
                    let (wik, ljk) = (w(i, k), l(j, k));
                    quote!(#wik * #ljk)
                })
                .collect();
            let (aij, wij, lij, invj) = (a(i, j), w(i, j), l(i, j), inv(j));
            let e = if terms.is_empty() {
                aij
            } else {
                let s = tree_sum(&terms);
                quote!(#aij - #s)
            };
            body.push(quote!(let #wij = #e;));
            body.push(quote!(let #lij = #wij * #invj;));
        }
        // d_i = a_ii - sum_k w_ik l_ik
        let terms: Vec<_> = (0..i)
            .filter(|&k| nz[i][k])
            .map(|k| {
                let (wik, lik) = (w(i, k), l(i, k));
                quote!(#wik * #lik)
            })
            .collect();
        let (aii, d, invi, row) = (a(i, i), ident(&format!("d{i}")), inv(i), index(i));
        let e = if terms.is_empty() {
            aii
        } else {
            let s = tree_sum(&terms);
            quote!(#aii - #s)
        };
        body.push(quote! {
            let #d = #e;
            if !(#d > 0.0 && #d.is_finite()) {
                return Err(#row);
            }
            let #invi = 1.0 / #d;
        });
        divisions += 1;
    }
    // L z = b (forward), y = D^-1 z, L^T x = y (backward).
    #[allow(clippy::needless_range_loop)] // i is the row's index in names and in rhs too
    for i in 0..n {
        let row = index(i);
        let terms: Vec<_> = (0..i)
            .filter(|&k| nz[i][k])
            .map(|k| {
                let (lik, zk) = (l(i, k), ident(&format!("z{k}")));
                quote!(#lik * #zk)
            })
            .collect();
        let zi = ident(&format!("z{i}"));
        let e = if terms.is_empty() {
            quote!(rhs[#row])
        } else {
            let s = tree_sum(&terms);
            quote!(rhs[#row] - #s)
        };
        let (yi, invi) = (y(i), inv(i));
        body.push(quote!(let #zi = #e; let #yi = #zi * #invi;));
    }
    for i in (0..n).rev() {
        let row = index(i);
        let terms: Vec<_> = (i + 1..n)
            .filter(|&k| nz[k][i])
            .map(|k| {
                let (lki, xk) = (l(k, i), ident(&format!("x{k}")));
                quote!(#lki * #xk)
            })
            .collect();
        let (xi, yi) = (ident(&format!("x{i}")), y(i));
        let e = if terms.is_empty() {
            quote!(#yi)
        } else {
            let s = tree_sum(&terms);
            quote!(#yi - #s)
        };
        body.push(quote!(let #xi = #e; rhs[#row] = #xi;));
    }
    let fill = (0..n)
        .map(|i| (0..i).filter(|&j| nz[i][j]).count())
        .sum::<usize>();
    let doc = format!(
        "Solves the projected system (dim {n}) in place: `rhs` <- `A^-1 rhs` for the packed \
         lower triangle `A` in `mass` (left unchanged), by a straight-line LDL^T on this scene's \
         pattern ({fill} off-diagonal entries of L with fill, {divisions} divisions, no square \
         root). `Err(i)`: the pivot `d_i` is not positive."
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
