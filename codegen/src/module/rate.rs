//! The fused state rates of the generated module: a system function and its solve inlined into
//! one `<function>_rate`, with its AVX2 twin; and the straight-line solves of the projected mass
//! matrices (`ldlt_solve_<solution>`) they call.

use crate::emit;
use quote::{format_ident, quote};

/// The largest first-order or nonlinear system (in operations) that is inlined, with its solve,
/// into a fused `<function>_rate` (the zero order always is): the three-beam scene's first-order
/// systems (1 045 and 899) are (its perturbed rhs took 619 instead of 688 ns in one `flexmb
/// bench` run), hub_arm_3d's (5 711 and 7 252) are not, so that their build does not compile them
/// twice, nor their AVX2 twins ([`fused_rate`]).
pub(super) const FUSE_LIMIT: usize = 3000;

/// A fused `<function>_rate` (doc `doc`): the system `system` on the `inputs` (name, size of
/// each `&[f64; size]`), then its solve `solve`, both inlined, the state rate written into the
/// output `dx` (name, size) as `kin`, then the solved velocities on `free` (`[kin, triangle,
/// free]` sizes in `sizes`) and 0 on the others; and its AVX2 twin `<function>_rate_avx2`, the
/// same function compiled with `#[target_feature(enable = "avx2")]`. The three-operand encoding
/// spares the register copies of the two-operand SSE2 code (the three-beam first-order rate:
/// about 24 % faster in a throwaway measurement); Rust does not contract `a * b + c` into FMA,
/// so the twin gives the same results bit for bit (`tests/generated_avx2.rs` checks it). x86_64
/// only; the runtime calls it where the CPU reports AVX2
/// (`flexmb_runtime::generated::cpu_has_avx2`).
///
/// And the own twin `<function>_rate_own`: the AVX2 twin at the numbers of the model the module
/// was generated from (`own`, the model's `*_PARAMS` constant, in place of `params`), so that
/// the compiler folds them into the code as it folded the constants of a module generated with
/// its numbers built in: the divisions by the constant pivots of the mass matrix, the products
/// of numbers. It goes with the model's own constants (not the scene's part that models of one
/// structure share) and has the twin's signature (its `params` unread); the runtime calls it
/// where the run's numbers are those. The same operations on the same values: the same results
/// bit for bit. Returns `(twin, rate, own twin, the spec's rate_avx2 and rate_own fields)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn fused_rate(
    rate: &proc_macro2::Ident,
    doc: &str,
    inputs: &[(&str, proc_macro2::TokenStream)],
    (dx, dx_size): (&str, &proc_macro2::Ident),
    [cp, ct, cf]: [&proc_macro2::Ident; 3],
    system: &proc_macro2::Ident,
    solve: &proc_macro2::Ident,
    free: &proc_macro2::Ident,
    own: &proc_macro2::Ident,
) -> (
    proc_macro2::TokenStream,
    proc_macro2::TokenStream,
    proc_macro2::TokenStream,
    proc_macro2::TokenStream,
) {
    let names: Vec<_> = inputs.iter().map(|(n, _)| format_ident!("{n}")).collect();
    // An empty size: a slice (the model's numbers).
    let types: Vec<_> = (inputs.iter())
        .map(|(_, s)| {
            if s.is_empty() {
                quote!(&[f64])
            } else {
                quote!(&[f64; #s])
            }
        })
        .collect();
    let dx = format_ident!("{dx}");
    let params = quote!(#(#names: #types),*, #dx: &mut [f64; #dx_size]);
    let twin = format_ident!("{rate}_avx2");
    let twin_doc = format!(
        "`{rate}` compiled for AVX2 (same operations, the same results bit for bit), which the \
         runtime calls where the CPU has it."
    );
    let own_twin = format_ident!("{rate}_own");
    let own_doc = format!(
        "`{twin}` at this model's numbers `{own}` (folded into the code; `params` is not read), \
         which the runtime calls where the run's numbers are these. The same results bit for bit."
    );
    // The own twin reads `own` where the others read `params`.
    let own_args: Vec<_> = (names.iter())
        .map(|n| {
            if n == "params" {
                quote!(&#own)
            } else {
                quote!(#n)
            }
        })
        .collect();
    (
        quote! {
            #[doc = #twin_doc]
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[inline(never)]
            pub fn #twin(#params) -> Result<(), usize> {
                #rate(#(#names),*, #dx)
            }
        },
        quote! {
            #[doc = #doc]
            #[inline(always)]
            pub fn #rate(#params) -> Result<(), usize> {
                let (mut kin, mut mass, mut rhs) = ([0.0; #cp], [0.0; #ct], [0.0; #cf]);
                #system(#(#names),*, &mut kin, &mut mass, &mut rhs);
                #solve(&mut mass, &mut rhs)?;
                #dx[..#cp].copy_from_slice(&kin);
                #dx[#cp..].fill(0.0);
                for (k, &i) in #free.iter().enumerate() {
                    #dx[#cp + i] = rhs[k];
                }
                Ok(())
            }
        },
        quote! {
            #[doc = #own_doc]
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[inline(never)]
            pub fn #own_twin(#params) -> Result<(), usize> {
                let _ = params;
                #rate(#(#own_args),*, #dx)
            }
        },
        quote! {
            #[cfg(target_arch = "x86_64")]
            rate_avx2: Some(#twin),
            #[cfg(not(target_arch = "x86_64"))]
            rate_avx2: None,
            #[cfg(target_arch = "x86_64")]
            rate_own: Some(#own_twin),
            #[cfg(not(target_arch = "x86_64"))]
            rate_own: None,
        },
    )
}

/// Emits `ldlt_solve_<key>`, the solve of the `n_free` x `n_free` mass matrix (packed size
/// `tri`) of the generated function `f` on its sparsity pattern, into `eqs`; returns its name.
pub(super) fn push_solve(
    eqs: &mut Vec<proc_macro2::TokenStream>,
    key: &str,
    n_free: usize,
    f: &serde_json::Value,
    tri: &proc_macro2::TokenStream,
    free: &proc_macro2::TokenStream,
    inline: emit::Inline,
) -> proc_macro2::Ident {
    let name = format!("ldlt_solve_{key}");
    eqs.push(emit::ldlt_solve(
        &name,
        n_free,
        &mass_nonzeros(f),
        tri,
        free,
        inline,
    ));
    format_ident!("{}", name)
}

/// The row-packed nonzero entries of a generated function's mass matrix (its second output),
/// sorted: the pattern `emit::ldlt_solve` follows.
fn mass_nonzeros(f: &serde_json::Value) -> Vec<usize> {
    let mut nonzeros = f["outputs"][1]["rows"]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|v| v.as_u64())
                .map(|v| v as usize)
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    nonzeros.sort_unstable();
    nonzeros.dedup();
    nonzeros
}
