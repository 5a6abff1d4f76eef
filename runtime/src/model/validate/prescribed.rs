//! `[[prescribed]]`: the root body's rotation about its body z axis as a given function
//! of time (see `crate::model::prescribed`). Checked after the bodies, so that the body can be
//! found by name and its initial state compared with the profile.

use super::*;

impl Cx<'_> {
    /// The prescribed motion of the model, if any; sets the root's initial `omega` to the
    /// profile's rate at `t = 0`.
    pub(super) fn prescribed(
        &self,
        raw: &RawModel,
        bodies: &mut [Body],
    ) -> Result<Option<Prescribed>> {
        let Some(first) = raw.prescribed.first() else {
            return Ok(None);
        };
        if let Some(second) = raw.prescribed.get(1) {
            return Err(self.at(
                ErrorKind::Value,
                second.span(),
                "a second `[[prescribed]]`: only the root body's rotation can be prescribed, once",
                "remove this table (one `[[prescribed]]` for the root)",
            ));
        }
        let who = "`[[prescribed]]`";
        let r = first.get_ref();
        let bv = self.required(who, "body", &r.body, first.span())?;
        let names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let Some(d) = names.iter().position(|n| n == bv.get_ref()) else {
            return Err(self.at(
                ErrorKind::Name,
                bv.span(),
                format!("{who}: there is no body named `{}`", bv.get_ref()),
                name_fix(bv.get_ref(), &names),
            ));
        };
        if bodies[d].parent.is_some() {
            return Err(self.at(
                ErrorKind::Value,
                bv.span(),
                format!(
                    "{who}: body `{}` is not the root; only the root's rotation can be prescribed \
                     (a child turns freely on its spherical hinge)",
                    bodies[d].name
                ),
                format!(
                    "prescribe the root `{}`, or make this body the root",
                    names[0]
                ),
            ));
        }
        let rv = self.required(who, "rotation", &r.rotation, first.span())?;
        let rotation = self.spin_profile(who, rv)?;
        let init = &bodies[0].initial;
        // Point at the offending key of the body's `initial` table when there is one.
        let raw_init = raw
            .body
            .iter()
            .find(|b| b.get_ref().name.as_ref().map(|n| n.get_ref()) == Some(&bodies[0].name))
            .and_then(|b| b.get_ref().initial.as_ref());
        let span_of = |key: &str| -> Range<usize> {
            let Some(i) = raw_init else {
                return bv.span();
            };
            let r = i.get_ref();
            let s = match key {
                "theta" => r.theta.as_ref().or(r.theta_deg.as_ref()).map(|v| v.span()),
                "omega" => r.omega.as_ref().map(|v| v.span()),
                _ => r.velocity.as_ref().map(|v| v.span()),
            };
            s.unwrap_or_else(|| i.span())
        };
        let bad = if init.theta.x != 0.0 || init.theta.y != 0.0 {
            Some((
                "theta",
                format!(
                "starts with theta.1 = {}, theta.2 = {}; the prescribed rotation is about body z \
                 with theta.1 = theta.2 = 0",
                init.theta.x, init.theta.y
            ),
            ))
        } else if init.omega != Vector3::zeros() {
            Some((
                "omega",
                "has an initial `omega`; the prescribed rotation sets it".to_string(),
            ))
        } else if init.velocity != Vector3::zeros() {
            Some((
                "velocity",
                "has an initial `velocity`; a body with prescribed rotation is held in translation"
                    .to_string(),
            ))
        } else {
            None
        };
        if let Some((key, what)) = bad {
            return Err(self.at(
                ErrorKind::Value,
                span_of(key),
                format!("{who}: body `{}` {what}", bodies[0].name),
                "remove `theta.1`/`theta.2`, `omega` and `velocity` from the body's `initial` \
                 (theta.3 and position may stay)",
            ));
        }
        bodies[0].initial.omega = Vector3::new(0.0, 0.0, rotation.rate(0.0));
        Ok(Some(Prescribed { body: 0, rotation }))
    }

    /// A required key of a rotation profile, with an example in the fix.
    fn spin_key<'r, T>(
        &self,
        who: &str,
        key: &str,
        v: &'r Option<S<T>>,
        table: &S<RawSpin>,
    ) -> Result<&'r S<T>> {
        v.as_ref().ok_or_else(|| {
            let example = match key {
                "rate" => "`rate = 6.0` (rad/s)",
                "duration" => "`duration = 15.0` (s, the spin-up time T_s)",
                "t" => "`t = [0.0, 10.0]` (s)",
                _ => "`value = [0.0, 1.0]` (rad/s, one rate per time)",
            };
            self.at(
                ErrorKind::Missing,
                table.span(),
                format!("{who}: missing `{key}`"),
                format!("add {example}"),
            )
        })
    }

    fn spin_profile(&self, who: &str, v: &S<RawSpin>) -> Result<SpinProfile> {
        let r = v.get_ref();
        let who = format!("{who}: `rotation`");
        let kind = *r
            .kind
            .as_ref()
            .ok_or_else(|| {
                self.at(
                    ErrorKind::Missing,
                    v.span(),
                    format!("{who}: missing `kind`"),
                    "add `kind = \"spin_up\"`, `kind = \"constant_rate\"` or `kind = \"rate_table\"`",
                )
            })?
            .get_ref();
        let (this, allowed): (&str, &[&str]) = match kind {
            RawSpinKind::SpinUp => ("spin_up", &["rate", "duration"]),
            RawSpinKind::ConstantRate => ("constant_rate", &["rate"]),
            RawSpinKind::RateTable => ("rate_table", &["t", "value"]),
        };
        let keys = [
            ("rate", r.rate.as_ref().map(|x| x.span())),
            ("duration", r.duration.as_ref().map(|x| x.span())),
            ("t", r.t.as_ref().map(|x| x.span())),
            ("value", r.value.as_ref().map(|x| x.span())),
        ];
        if let Some((key, Some(s))) = keys
            .iter()
            .find(|(k, s)| s.is_some() && !allowed.contains(k))
        {
            return Err(self.at(
                ErrorKind::Unknown,
                s.clone(),
                format!("{who}: a {this} rotation does not take `{key}`"),
                format!(
                    "remove `{key}` (a {this} rotation takes {})",
                    allowed.join(", ")
                ),
            ));
        }
        match kind {
            RawSpinKind::SpinUp => {
                let rate = self.finite(&who, "rate", self.spin_key(&who, "rate", &r.rate, v)?)?;
                let duration = self.positive(
                    &who,
                    "duration",
                    self.spin_key(&who, "duration", &r.duration, v)?,
                )?;
                Ok(SpinProfile::SpinUp { rate, duration })
            }
            RawSpinKind::ConstantRate => {
                let rate = self.finite(&who, "rate", self.spin_key(&who, "rate", &r.rate, v)?)?;
                Ok(SpinProfile::ConstantRate { rate })
            }
            RawSpinKind::RateTable => {
                let tv = self.spin_key(&who, "t", &r.t, v)?;
                let t = self.table_times(&who, tv, "give times from 0, e.g. `t = [0.0, 10.0]`")?;
                if t[0] != 0.0 {
                    return Err(self.at(
                        ErrorKind::Value,
                        tv.span(),
                        format!(
                            "{who}: `t` starts at {} s; a rate table starts at 0 s",
                            t[0]
                        ),
                        "make t[0] = 0 (the rate there is the initial rate)",
                    ));
                }
                let vv = self.spin_key(&who, "value", &r.value, v)?;
                let rate =
                    self.table_values(&who, vv, t.len(), "give one rate (rad/s) per time")?;
                Ok(SpinProfile::RateTable { t, rate })
            }
        }
    }
}
