//! Torque profiles (`profile = { kind = ... }`) and the time tables they share with
//! `[[prescribed]]`.

use super::*;

impl Cx<'_> {
    /// The times `t` of a table (torque profiles, prescribed rates): at least 2, finite,
    /// strictly increasing; `fix_few` is the fix for too few.
    pub(super) fn table_times(
        &self,
        who: &str,
        tv: &S<Vec<f64>>,
        fix_few: &str,
    ) -> Result<Vec<f64>> {
        let n = tv.get_ref().len();
        if n < 2 {
            return Err(self.at(
                ErrorKind::Value,
                tv.span(),
                format!("{who}: `t` needs at least 2 points, got {n}"),
                fix_few,
            ));
        }
        let t = self.list(who, "t", tv, n)?;
        if let Some(i) = (1..n).find(|&i| t[i] <= t[i - 1]) {
            return Err(self.at(
                ErrorKind::Value,
                tv.span(),
                format!(
                    "{who}: `t` must be strictly increasing, but t[{}] = {} follows t[{}] = {}",
                    i,
                    t[i],
                    i - 1,
                    t[i - 1]
                ),
                "sort the times and remove repeated ones",
            ));
        }
        Ok(t)
    }

    /// The `value` list of a table with `n` times: one finite value per time.
    pub(super) fn table_values(
        &self,
        who: &str,
        vv: &S<Vec<f64>>,
        n: usize,
        fix: &str,
    ) -> Result<Vec<f64>> {
        if vv.get_ref().len() != n {
            return Err(self.at(
                ErrorKind::Value,
                vv.span(),
                format!(
                    "{who}: `value` has {} elements but `t` has {n}",
                    vv.get_ref().len()
                ),
                fix,
            ));
        }
        self.list(who, "value", vv, n)
    }

    pub(super) fn profile(&self, who: &str, v: &S<RawProfile>) -> Result<Profile> {
        let r = v.get_ref();
        let who = format!("{who}: `profile`");
        let kind = *r
            .kind
            .as_ref()
            .ok_or_else(|| {
                self.at(
                    ErrorKind::Missing,
                    v.span(),
                    format!("{who}: missing `kind`"),
                    "add `kind = \"bang_bang\"`, `\"table\"`, `\"switched\"` or `\"versine_switched\"`",
                )
            })?
            .get_ref();
        // The keys of each kind; a key of another kind is reported at its value.
        let keys = [
            ("amplitude", r.amplitude.as_ref().map(|x| x.span())),
            ("switch", r.switch.as_ref().map(|x| x.span())),
            ("end", r.end.as_ref().map(|x| x.span())),
            ("t", r.t.as_ref().map(|x| x.span())),
            ("value", r.value.as_ref().map(|x| x.span())),
            ("interpolation", r.interpolation.as_ref().map(|x| x.span())),
            ("switches", r.switches.as_ref().map(|x| x.span())),
            ("ramp", r.ramp.as_ref().map(|x| x.span())),
        ];
        let kinds: [(RawProfileKind, &str, &[&str]); 4] = [
            (
                RawProfileKind::BangBang,
                "bang_bang",
                &["amplitude", "switch", "end"],
            ),
            (
                RawProfileKind::Table,
                "table",
                &["t", "value", "interpolation"],
            ),
            (
                RawProfileKind::Switched,
                "switched",
                &["amplitude", "switches", "end"],
            ),
            (
                RawProfileKind::VersineSwitched,
                "versine_switched",
                &["amplitude", "switches", "end", "ramp"],
            ),
        ];
        let this = kinds.iter().find(|k| k.0 == kind).map_or("", |k| k.1);
        let allowed = kinds.iter().find(|k| k.0 == kind).map_or(&[][..], |k| k.2);
        if let Some((key, Some(sp))) = keys
            .iter()
            .find(|(k, sp)| sp.is_some() && !allowed.contains(k))
        {
            let owners: Vec<&str> = kinds
                .iter()
                .filter(|k| k.2.contains(key))
                .map(|k| k.1)
                .collect();
            return Err(self.at(
                ErrorKind::Unknown,
                sp.clone(),
                format!(
                    "{who}: `{key}` is a key of {} profiles, but this profile is {this}",
                    owners.join(" and ")
                ),
                format!("remove `{key}`, or set `kind = \"{}\"`", owners[0]),
            ));
        }
        // `amplitude` and `end`, which every kind but `table` has.
        let amplitude_end = || -> Result<(f64, f64)> {
            let amplitude = self.finite(
                &who,
                "amplitude",
                self.required(&who, "amplitude", &r.amplitude, v.span())?,
            )?;
            let en = self.required(&who, "end", &r.end, v.span())?;
            Ok((amplitude, self.positive(&who, "end", en)?))
        };
        match kind {
            RawProfileKind::BangBang => {
                let (amplitude, end) = amplitude_end()?;
                let sw = self.required(&who, "switch", &r.switch, v.span())?;
                let switch = self.positive(&who, "switch", sw)?;
                if switch >= end {
                    return Err(self.at(
                        ErrorKind::Value,
                        sw.span(),
                        format!("{who}: `switch` = {switch} s must come before `end` = {end} s"),
                        "choose 0 < switch < end, e.g. `switch = 2.0, end = 4.0`",
                    ));
                }
                Ok(Profile::BangBang {
                    amplitude,
                    switch,
                    end,
                })
            }
            RawProfileKind::Table => {
                let tv = self.required(&who, "t", &r.t, v.span())?;
                let t = self.table_times(&who, tv, &hint("t"))?;
                let n = t.len();
                if t[0] < 0.0 {
                    return Err(self.at(
                        ErrorKind::Value,
                        tv.span(),
                        format!(
                            "{who}: `t` starts at {} s, before the run starts (0 s)",
                            t[0]
                        ),
                        "make t[0] >= 0",
                    ));
                }
                let vv = self.required(&who, "value", &r.value, v.span())?;
                let value = self.table_values(&who, vv, n, "give one value per time")?;
                let interpolation = match r.interpolation.as_ref().map(|i| *i.get_ref()) {
                    None | Some(RawInterpolation::Linear) => Interpolation::Linear,
                    Some(RawInterpolation::Hold) => Interpolation::Hold,
                };
                Ok(Profile::Table {
                    t,
                    value,
                    interpolation,
                })
            }
            RawProfileKind::Switched | RawProfileKind::VersineSwitched => {
                let (amplitude, end) = amplitude_end()?;
                let sv = self.required(&who, "switches", &r.switches, v.span())?;
                let switches = self.list(&who, "switches", sv, sv.get_ref().len())?;
                let n = switches.len();
                if let Some(i) = (0..n).find(|&i| {
                    let before = if i == 0 { 0.0 } else { switches[i - 1] };
                    switches[i] <= before || switches[i] >= end
                }) {
                    return Err(self.at(
                        ErrorKind::Value,
                        sv.span(),
                        format!(
                            "{who}: `switches` must increase strictly inside (0, end = {end} s), \
                             but switches[{i}] = {} s",
                            switches[i]
                        ),
                        hint("switches"),
                    ));
                }
                if kind == RawProfileKind::Switched {
                    return Ok(Profile::Switched {
                        amplitude,
                        switches,
                        end,
                    });
                }
                let rv = self.required(&who, "ramp", &r.ramp, v.span())?;
                let ramp = self.positive(&who, "ramp", rv)?;
                let shortest = std::iter::once(0.0)
                    .chain(switches.iter().copied())
                    .chain(std::iter::once(end))
                    .collect::<Vec<_>>()
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .fold(f64::INFINITY, f64::min);
                if ramp > 0.5 * shortest {
                    return Err(self.at(
                        ErrorKind::Value,
                        rv.span(),
                        format!(
                            "{who}: `ramp` = {ramp} s is longer than half the shortest piece \
                             ({shortest} s), so the rise and fall of a pulse would overlap"
                        ),
                        format!("make `ramp` at most {}", 0.5 * shortest),
                    ));
                }
                Ok(Profile::VersineSwitched {
                    amplitude,
                    switches,
                    end,
                    ramp,
                })
            }
        }
    }
}
