//! `[simulation]`: the time span, the output step and the integrator settings.

use super::*;

impl Cx<'_> {
    pub(super) fn simulation(&self, s: &S<RawSimulation>) -> Result<Simulation> {
        let who = "`[simulation]`";
        let r = s.get_ref();
        let t_end = self.positive(
            who,
            "t_end",
            self.required(who, "t_end", &r.t_end, s.span())?,
        )?;
        let out = self.required(who, "output_step", &r.output_step, s.span())?;
        let output_step = self.positive(who, "output_step", out)?;
        if output_step > t_end {
            return Err(self.at(
                ErrorKind::Value,
                out.span(),
                format!(
                    "{who}: `output_step` = {output_step} s is longer than `t_end` = {t_end} s"
                ),
                format!("choose an output step of at most {t_end} s"),
            ));
        }
        crate::limits::check_output_points(t_end, output_step, "`t_end`", "`output_step`")
            .map_err(|why| self.refused(who, out.span(), why))?;
        let integrator = match r.integrator.as_ref().map(|i| *i.get_ref()) {
            Some(RawIntegrator::Rk4) => IntegratorKind::Rk4,
            None | Some(RawIntegrator::Dp45) => IntegratorKind::Dp45,
            Some(RawIntegrator::Dop853) => IntegratorKind::Dop853,
            Some(RawIntegrator::TrBdf2) => IntegratorKind::TrBdf2,
            Some(RawIntegrator::Esdirk4) => IntegratorKind::Esdirk4,
            Some(RawIntegrator::Etdrk4) => IntegratorKind::Etdrk4,
        };
        let rtol = r
            .rtol
            .as_ref()
            .map(|v| self.positive(who, "rtol", v))
            .transpose()?
            .unwrap_or(1e-8);
        // A fixed-step method takes no tolerance (a `--integrator` on the command line that does
        // is checked by `integrate`).
        if let (Some(v), false) = (&r.rtol, integrator.is_fixed_step()) {
            if rtol < crate::limits::MIN_RTOL {
                // The file's own fix names the key.
                let why = crate::limits::Refusal {
                    fix: format!("set `rtol` to at least {:e}", crate::limits::MIN_RTOL),
                    ..crate::limits::rtol_too_small(rtol)
                };
                return Err(self.refused(who, v.span(), why));
            }
        }
        let atol = r
            .atol
            .as_ref()
            .map(|v| self.positive(who, "atol", v))
            .transpose()?
            .unwrap_or(rtol * 1e-2);
        let dt =
            r.dt.as_ref()
                .map(|v| self.positive(who, "dt", v))
                .transpose()?
                .unwrap_or(output_step / 10.0);
        if let Some(v) = &r.dt {
            if integrator.is_fixed_step() && t_end / dt > crate::limits::MAX_STEPS as f64 {
                return Err(self.at(
                    ErrorKind::Value,
                    v.span(),
                    format!(
                        "{who}: a fixed step `dt` = {} s over `t_end` = {} s is {:.3e} steps, \
                         more than the integrators' cap of {}",
                        crate::limits::short(dt),
                        crate::limits::short(t_end),
                        t_end / dt,
                        crate::limits::MAX_STEPS
                    ),
                    format!(
                        "set `dt` to at least {:e} s",
                        t_end / crate::limits::MAX_STEPS as f64
                    ),
                ));
            }
        }
        let first_order = match r.first_order.as_ref().map(|i| *i.get_ref()) {
            None | Some(super::file::RawFirstOrder::Paper) => FirstOrderForm::Paper,
            Some(super::file::RawFirstOrder::FreeJoint) => FirstOrderForm::FreeJoint,
        };
        let geometric_stiffening = r
            .geometric_stiffening
            .as_ref()
            .is_some_and(|g| *g.get_ref());
        let gravity = match &r.gravity {
            None => Vector3::zeros(),
            Some(g) => self.vec3("[simulation]", "gravity", g)?,
        };
        Ok(Simulation {
            t_end,
            output_step,
            integrator,
            rtol,
            atol,
            dt,
            first_order,
            geometric_stiffening,
            gravity,
        })
    }
}
