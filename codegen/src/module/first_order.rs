//! The first-order systems (78) of the generated module, free-joint form and the paper's (on the
//! constraint (59)), their solves, fused rates and the `PerturbedSpec` of each form.

use super::rate::{fused_rate, push_solve, FUSE_LIMIT};
use super::{indices, Parts, Scene};
use crate::{emit, CodegenError};
use quote::{format_ident, quote};

/// `eq78_first_order_<form>` or `eqs59_78_first_order_<form>` (the function `f`, named `fname`):
/// the system, its solve, its size constants, its fused rate and the solution's `PerturbedSpec`.
pub(super) fn push(
    scene: &Scene,
    f: &serde_json::Value,
    fname: &str,
    form: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    let Scene {
        lay,
        json,
        funcs,
        n_q,
        sensors,
        ..
    } = scene;
    let (p, key, spec, variant) = match form {
        "free_joint" => (
            "N1F",
            "first_order_free_joint",
            "FIRST_ORDER_FREE_JOINT",
            quote!(FreeJoint),
        ),
        _ => (
            "N1P",
            "first_order_paper",
            "FIRST_ORDER_PAPER",
            quote!(Paper),
        ),
    };
    let n_pos1 = if form == "free_joint" {
        lay.n_pos()
    } else {
        6 + lay.n_q_total()
    };
    let doc = if form == "free_joint" {
        "The first-order system (78) of the perturbed solution, free-joint form: the \
             linearization of eqs. (18)-(19) about the zero-order motion, at the zero-order \
             state `x0` with its velocity rates `a0` (from `eq57_zero_order`), for the \
             first-order state `x1 = [U_11, beta_1..N, q, V_11, w_1..N, p]` (the nonlinear \
             layout; R = R_0 + C_0^T U_11, theta = theta_0 + D_0^-1 beta): `kin` = the \
             kinematic rows (38), `mass` = the packed `T^T M T` at the zero-order state on \
             `FIRST_ORDER_FREE_JOINT.free`, `rhs` = `-(R0 + dR)`: the nonlinear residual at \
             the zero-order motion (the disturbance, with the hinge reactions) and its \
             directional derivative along `x1`. `params`: as `eqs18_19_nonlinear`'s."
    } else {
        "The first-order system (78) of the perturbed solution in the paper's form: the \
             free-joint system on the constraint (59) (`beta_q1 = C_qp (beta_p1 + Psi q_p)`, \
             `w_q1 = C_qp (w~_p0 Psi q_p + w_p1 + Psi p_p)`), first-order state `x1 = [U_11, \
             beta_11, q, V_11, w_11, p]`: `kin` = the tied coordinates' kinematic rows (38), \
             exact since (59) is consistent with them, `mass` = `P22^T (T^T M T) P22` \
             packed on `FIRST_ORDER_PAPER.free`, `rhs` = `P22^T` times the free-joint \
             right-hand side less the known part of the free-joint accelerations. `params`: as \
             `eqs18_19_nonlinear`'s."
    };
    let free = indices(&json["free"][key]);
    let (n_free, n_tri) = (free.len(), free.len() * (free.len() + 1) / 2);
    let c = |s: &str| format_ident!("{p}_{s}");
    let (cx, cp, cf, ct) = (c("X"), c("POS"), c("FREE"), c("TRI"));
    let ops = emit::operation_count(f);
    // A first-order system of at most `FUSE_LIMIT` operations and its solve are
    // inlined into a fused `<function>_rate` (below), as the zero order's are.
    let fused = ops <= FUSE_LIMIT;
    let inline = if fused {
        emit::Inline::Always
    } else {
        emit::Inline::Never
    };
    out.eqs.push(emit::function_inlined(
        f,
        doc,
        &[
            quote!(N0_X),
            quote!(N0_POS),
            quote!(#cx),
            quote!(N_TAU),
            quote!(N_ACT),
            quote!(),
        ],
        &[quote!(#cp), quote!(#ct), quote!(#cf)],
        inline,
    )?);
    // The first-order mass matrix gets its own straight-line LDL^T too (the packed
    // Cholesky loop was 45 % of a three-beam perturbed run's profile).
    let solve = push_solve(
        &mut out.eqs,
        key,
        n_free,
        f,
        &quote!(#ct),
        &quote!(#cf),
        inline,
    );
    out.operations.push((fname.to_string(), ops));
    let reads: Vec<_> = emit::input_reads(f, 2)
        .into_iter()
        .map(emit::index)
        .collect();
    let free: Vec<_> = free.into_iter().map(emit::index).collect();
    let [n_x, n_pos, n_free, n_tri, ops] =
        [2 * n_pos1, n_pos1, n_free, n_tri, ops].map(emit::index);
    let spec = format_ident!("{spec}");
    let fid = format_ident!("{}", fname);
    let jac_name = format!("eqs57_78_jacobian_{form}");
    let jac = if funcs
        .iter()
        .any(|g| g["name"].as_str() == Some(jac_name.as_str()))
    {
        let j = format_ident!("{jac_name}");
        quote!(Some(#j))
    } else {
        quote!(None)
    };
    let what = format!("the first-order system ({form})");
    let spec_doc = format!(
        "The generated perturbed solution (eq. 57 and {what}) of this scene, for \
             `flexmb_runtime::generated::perturbed::PerturbedScene`."
    );
    out.eqs.push(quote! {
            #[doc = concat!("State dimension of ", #what, ".")]
            pub const #cx: usize = #n_x;
            #[doc = concat!("Positions (= velocities) of ", #what, ".")]
            pub const #cp: usize = #n_pos;
            #[doc = concat!("Free (not held) velocities of ", #what, ": the size of its projected system.")]
            pub const #cf: usize = #n_free;
            #[doc = concat!("Packed lower triangle of the mass matrix of ", #what, ".")]
            pub const #ct: usize = #n_tri;
        });
    let mut spec_twin = quote!(rate_avx2: None, rate_own: None,);
    let spec_rate = if fused {
        let rate = format_ident!("{fname}_rate");
        let free_const = format_ident!("FREE_{}", key.to_uppercase());
        let rate_doc = format!(
            "The first-order state rate `dx1 = [kin; e1_dot]` of eq. (78) ({form} form) \
                 at `(x0, a0, x1, tau, force, params)`: `{fname}`, then `{solve}` on its mass \
                 matrix, both inlined here (the mass matrix's constant entries fold into \
                 the factorization), `e1_dot` on the free velocities `{free_const}` and 0 \
                 on the held ones; what `flexmb_runtime::generated::perturbed::\
                 PerturbedScene` calls per right-hand side. `Err(i)`: as `{solve}`."
        );
        let (twin, rate_fn, own_twin, twin_field) = fused_rate(
            &rate,
            &rate_doc,
            &[
                ("x0", quote!(N0_X)),
                ("a0", quote!(N0_POS)),
                ("x1", quote!(#cx)),
                ("tau", quote!(N_TAU)),
                ("force", quote!(N_ACT)),
                ("params", quote!()),
            ],
            ("dx1", &cx),
            [&cp, &ct, &cf],
            &fid,
            &solve,
            &free_const,
            &format_ident!("NONLINEAR_PARAMS"),
        );
        spec_twin = twin_field;
        out.eqs.push(twin);
        out.numbers.push(own_twin);
        out.eqs.push(quote! {
                #[doc = concat!("Velocity indices (within the first-order velocity block) of the unknowns of ", #what, "'s projected system; the others are held.")]
                pub const #free_const: [usize; #cf] = [#(#free),*];
                #rate_fn
            });
        quote!(Some(#rate))
    } else {
        quote!(None)
    };
    out.perturbed = true;
    out.specs.push(quote! {
            #[doc = #spec_doc]
            pub static #spec: PerturbedSpec<N0_X, N0_POS, N0_FREE, N0_TRI, #cx, #cp, #cf, #ct, N_TAU, N_ACT> = PerturbedSpec {
                zero: &ZERO,
                form: FirstOrderForm::#variant,
                function: #fname,
                free: [#(#free),*],
                reads: &[#(#reads),*],
                system: #fid,
                jacobian: #jac,
                params: &NONLINEAR_PARAMS,
                prepare: Some(eqs18_19_params),
                numbers: NONLINEAR_NUMBERS,
                #sensors
                n_q: #n_q,
                solve: #solve,
                rate: #spec_rate,
                #spec_twin
                operations: #ops,
            };
        });
    Ok(())
}
