//! The system functions of the generated module's solutions (the nonlinear equations (18)-(19),
//! the zero order's (57)), their solves, size constants, fused rates and the `SceneSpec` of each;
//! with the functions they use: the velocity sensors (87) and the zero order's `params`.

use super::rate::{fused_rate, push_solve, FUSE_LIMIT};
use super::{indices, Parts, Scene};
use crate::{emit, CodegenError};
use quote::{format_ident, quote};

/// `eq87_velocity_sensors`: what the control law measures.
pub(super) fn velocity_sensors(
    f: &serde_json::Value,
    fname: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    // Inlined into its own twin below (the runtime calls both through the spec's pointers).
    out.eqs.push(emit::function_inlined(
        f,
        "The collocated velocity sensors of eq. (87): `velocity[i] = d_i^T Phi_i p` of \
             actuator `i` (m/s; 0 on a rigid body) from the elastic rates `p` of all bodies \
             (the last entries of the nonlinear state and of both first-order states; one \
             per elastic coordinate), `velocity` one per actuator. What \
             `flexmb_runtime::control::Measured` carries besides the state. `params`: as \
             `eqs18_19_nonlinear`'s.",
        &[quote!(), quote!()],
        &[quote!()],
        emit::Inline::Always,
    )?);
    out.numbers.push(quote! {
        /// `eq87_velocity_sensors` at this model's numbers `NONLINEAR_PARAMS` (folded into the
        /// code; `params` is not read), which the runtime calls where the run's numbers are
        /// these. The same results bit for bit.
        #[inline(never)]
        pub fn eq87_velocity_sensors_own(p: &[f64], params: &[f64], velocity: &mut [f64]) {
            let _ = params;
            eq87_velocity_sensors(p, &NONLINEAR_PARAMS, velocity)
        }
    });
    out.operations
        .push((fname.to_string(), emit::operation_count(f)));
    Ok(())
}

/// `eq57_zero_order_params` or `eqs18_19_params`: a family's `params` from the model's
/// numbers, with the `params` and the count of numbers of the model the module was generated
/// from (`ZERO_PARAMS`, `ZERO_NUMBERS`; `NONLINEAR_PARAMS`, `NONLINEAR_NUMBERS`).
pub(super) fn params(
    scene: &Scene,
    f: &serde_json::Value,
    fname: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    let (family, user, order, list) = if fname == "eq57_zero_order_params" {
        (
            "zero",
            "`eq57_zero_order`",
            "the nonzero masses, first moments, inertias, hinge points and torquer axes in the \
             order of `flexmb_runtime::zero_order::Equations0::map_numbers`",
            "`flexmb_runtime::generated::numbers::zero_order`",
        )
    } else {
        (
            "nonlinear",
            "every function built on the nonlinear formulation (`eqs18_19_nonlinear`, its \
             Jacobian, the sensors, both first-order systems and the perturbed Jacobians)",
            "the nonzero integrals, hinge points, shape functions at the hinges and load \
             points, and the loads' points and directions in the order of \
             `flexmb_runtime::nonlinear::Nonlinear::map_numbers`",
            "`flexmb_runtime::generated::numbers::nonlinear`",
        )
    };
    let doc = format!(
        "What {user} reads of the model's numbers alone, from those numbers (`numbers`: \
         {order}, as {list} lists them): its `params`, computed once per model so that the \
         right-hand side does not compute them again."
    );
    out.eqs
        .push(emit::function(f, &doc, &[quote!()], &[quote!()])?);
    out.operations
        .push((fname.to_string(), emit::operation_count(f)));
    // The model's numbers through the emitted function itself, so that these constants are, bit
    // for bit, what the runtime's call of it computes for this model (`rate_own` runs on them
    // where those are equal).
    let numbers = if family == "zero" {
        flexmb_runtime::generated::numbers::zero_order(scene.model)
    } else {
        flexmb_runtime::generated::numbers::nonlinear(scene.model)
    };
    let values = emit::evaluate(f, &[&numbers])?.swap_remove(0);
    let n = emit::index(values.len());
    let numbers = emit::index(f["inputs"][0]["size"].as_u64().unwrap_or(0) as usize);
    let values = values.iter().map(|&v| emit::number(v));
    let upper = family.to_uppercase();
    let (c_params, c_numbers) = (
        format_ident!("{upper}_PARAMS"),
        format_ident!("{upper}_NUMBERS"),
    );
    let doc_params = format!(
        "The `params` of {user} for the model this module was generated from (`{fname}` at \
         its numbers). Another model of the same structure runs the same functions with its own."
    );
    let doc_numbers = format!("How many numbers `{fname}` reads.");
    out.numbers.push(quote! {
        #[doc = #doc_params]
        pub const #c_params: [f64; #n] = [#(#values),*];
        #[doc = #doc_numbers]
        pub const #c_numbers: usize = #numbers;
    });
    Ok(())
}

/// `eqs18_19_nonlinear` or `eq57_zero_order` (the function `f`, named `fname`): the system, its
/// solve, its size constants, its fused rate and the solution's `SceneSpec`.
pub(super) fn push(
    scene: &Scene,
    f: &serde_json::Value,
    fname: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    let Scene {
        lay,
        json,
        funcs,
        prescribed,
        theta_2,
        n_q,
        sensors,
        ..
    } = scene;
    let n_bodies = lay.n_bodies;
    // (prefix of the size constants, solution, key of `free`, state dim, positions, doc)
    let (p, kind, key, n_x, n_pos, doc) = match fname {
            "eqs18_19_nonlinear" => (
                "N",
                quote!(Nonlinear),
                "nonlinear",
                lay.dim(),
                lay.n_pos(),
                "The full nonlinear equations of this scene: `kin` = the kinematic rows (19) \
                 (`R_dot_1`, `theta_dot`, `q_dot`; dim N_POS), `mass` = the lower triangle, \
                 packed by rows, of the projected mass matrix `sum T_s^T Mass_s(q) T_s` of eq. (18) \
                 on the free velocities `NONLINEAR.free` (dim N_TRI), `rhs` = the projected \
                 right-hand side `sum T_s^T (rhs_s + loads_s - Mass_s a_s)` of eqs. (18), (25)-(28) \
                 on the same velocities (dim N_FREE). `tau`: torquer torques (N m), `force`: \
                 actuator force amplitudes (N; the runtime's control law computes them from \
                 `eq87_velocity_sensors`); `params`: what `eqs18_19_params` computes from the \
                 model's numbers.",
            ),
            "eq57_zero_order" => (
                "N0",
                quote!(Zero),
                "zero",
                6 * (n_bodies + 1),
                3 + 3 * n_bodies,
                "The zero-order (rigid-body maneuver) equations of this scene, eq. (57), on the \
                 state `[R_1, theta_1..theta_N, V_1, omega_1..omega_N]` (45a): `kin` = the \
                 kinematic rows (31) (`R_dot_1 = C_1^T V_1`, `theta_dot`; dim N0_POS), `mass` = \
                 the packed lower triangle of `T_0^T M_0 T_0` on the free velocities `ZERO.free` \
                 (dim N0_TRI), `rhs` = `T_0^T [C_0 x^u + B_0 f - M_0 T_0-dot x]` on the same \
                 velocities (dim N0_FREE). `tau`: torquer torques (N m); `force` is empty (the \
                 actuators feed back elastic motion, which is first order).",
            ),
            other => {
                return Err(CodegenError::Script(format!(
                    "unknown generated function `{other}`"
                )))
            }
        };
    let free = indices(&json["free"][key]);
    let (n_free, n_tri) = (free.len(), free.len() * (free.len() + 1) / 2);
    let c = |s: &str| format_ident!("{p}_{s}");
    let (cx, cp, cf, ct) = (c("X"), c("POS"), c("FREE"), c("TRI"));
    let na = if key == "zero" {
        quote!(0)
    } else {
        quote!(N_ACT)
    };
    // The zero-order system and a nonlinear one of at most `FUSE_LIMIT` operations run once
    // per right-hand side with their solve: both are inlined into a fused `<function>_rate`
    // (below).
    let ops = emit::operation_count(f);
    let fused = key == "zero" || ops <= FUSE_LIMIT;
    let inline = if fused {
        emit::Inline::Always
    } else {
        emit::Inline::Never
    };
    out.eqs.push(emit::function_inlined(
        f,
        doc,
        &[quote!(#cx), quote!(N_TAU), na.clone(), quote!()],
        &[quote!(#cp), quote!(#ct), quote!(#cf)],
        inline,
    )?);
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
    let reads: Vec<_> = emit::input_reads(f, 0)
        .into_iter()
        .map(emit::index)
        .collect();
    let free: Vec<_> = free.into_iter().map(emit::index).collect();
    let free_const = format_ident!("FREE_{}", key.to_uppercase());
    let [n_x, n_pos, n_free, n_tri, ops] = [n_x, n_pos, n_free, n_tri, ops].map(emit::index);
    let spec = format_ident!("{}", key.to_uppercase());
    let has_jacobian = funcs
        .iter()
        .any(|g| g["name"].as_str() == Some("eqs18_19_jacobian"));
    let jac = if key == "nonlinear" && has_jacobian {
        quote!(Some(eqs18_19_jacobian))
    } else {
        quote!(None)
    };
    let (spec_sensors, spec_n_q) = if key == "zero" {
        (quote!(sensors: None, sensors_own: None,), emit::index(0))
    } else {
        (sensors.clone(), n_q.clone())
    };
    let fid = format_ident!("{}", fname);
    let what = format!("the `{key}` solution");
    let spec_doc =
        format!("The generated {what} of this scene, for `flexmb_runtime::generated::Scene`.");
    out.eqs.push(quote! {
            #[doc = concat!("State dimension of ", #what, ".")]
            pub const #cx: usize = #n_x;
            #[doc = concat!("Positions (= velocities) of ", #what, ".")]
            pub const #cp: usize = #n_pos;
            #[doc = concat!("Free (not locked) velocities of ", #what, ": the size of its projected system.")]
            pub const #cf: usize = #n_free;
            #[doc = concat!("Packed lower triangle of the projected mass matrix of ", #what, ".")]
            pub const #ct: usize = #n_tri;
            #[doc = concat!("Velocity indices (within the velocity block) of the unknowns of ", #what, "'s projected system; the others are locked.")]
            pub const #free_const: [usize; #cf] = [#(#free),*];
        });
    // The whole state rate in one function (what `Scene` calls per right-hand side): the
    // system and its solve inlined into it, `dx` written directly.
    let mut spec_twin = quote!(rate_avx2: None, rate_own: None,);
    let spec_rate = if fused {
        let rate = format_ident!("{fname}_rate");
        let own = format_ident!(
            "{}_PARAMS",
            if key == "zero" { "ZERO" } else { "NONLINEAR" }
        );
        let (what_rate, eq) = if key == "zero" {
            ("zero-order", "eq. (57)")
        } else {
            ("nonlinear", "eqs. (18)-(19)")
        };
        let rate_doc = format!(
            "The {what_rate} state rate `dx = [kin; v_dot]` of {eq} at `(x, tau, force)`: \
                 `{fname}`, then `{solve}` on its mass matrix, both inlined here (the mass \
                 matrix's constant entries fold into the factorization), `v_dot` on the free \
                 velocities `{free_const}` and 0 on the locked ones; what \
                 `flexmb_runtime::generated::Scene` calls per right-hand side. `Err(i)`: as \
                 `{solve}`."
        );
        let (twin, rate_fn, own_twin, twin_field) = fused_rate(
            &rate,
            &rate_doc,
            &[
                ("x", quote!(#cx)),
                ("tau", quote!(N_TAU)),
                ("force", quote!(#na)),
                ("params", quote!()),
            ],
            ("dx", &cx),
            [&cp, &ct, &cf],
            &fid,
            &solve,
            &free_const,
            &own,
        );
        spec_twin = twin_field;
        out.eqs.push(twin);
        out.numbers.push(own_twin);
        out.eqs.push(rate_fn);
        quote!(Some(#rate))
    } else {
        quote!(None)
    };
    let spec_prescribed = if *prescribed {
        let i = emit::index(flexmb_runtime::generated::PRESCRIBED_VELOCITY);
        quote!(Some(#i))
    } else {
        quote!(None)
    };
    // The numbers the function takes (`params`): those of the model it was generated from,
    // for a caller without the runtime (the runtime fills them from the model it runs).
    let (spec_params, spec_prepare, spec_numbers) = if key == "zero" {
        (
            quote!(&ZERO_PARAMS),
            quote!(Some(eq57_zero_order_params)),
            quote!(ZERO_NUMBERS),
        )
    } else {
        (
            quote!(&NONLINEAR_PARAMS),
            quote!(Some(eqs18_19_params)),
            quote!(NONLINEAR_NUMBERS),
        )
    };
    out.specs.push(quote! {
        #[doc = #spec_doc]
        pub static #spec: SceneSpec<#cx, #cp, #cf, #ct, N_TAU, #na> = SceneSpec {
            name: NAME,
            source: SOURCE,
            model_text: MODEL_TEXT,
            source_hash: SOURCE_HASH,
            solution: SolutionKind::#kind,
            function: #fname,
            free: #free_const,
            theta_2: &[#(#theta_2),*],
            reads: &[#(#reads),*],
            prescribed: #spec_prescribed,
            system: #fid,
            params: #spec_params,
            prepare: #spec_prepare,
            numbers: #spec_numbers,
            #spec_sensors
            n_q: #spec_n_q,
            jacobian: #jac,
            solve: #solve,
            rate: #spec_rate,
            #spec_twin
            operations: #ops,
        };
    });
    Ok(())
}
