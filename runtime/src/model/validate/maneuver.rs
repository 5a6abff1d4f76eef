//! `[maneuver]`: the torquer to design and the target of the minimum-time maneuver.

use super::*;

impl Cx<'_> {
    /// `[maneuver]`: the torquer to design (one with `max_torque`) and the target.
    pub(super) fn maneuver(
        &self,
        m: &S<RawManeuver>,
        torquers: &[Torquer],
        find_body: &FindBody<'_>,
    ) -> Result<Maneuver> {
        let who = "`[maneuver]`";
        let r = m.get_ref();
        let limited: Vec<usize> = (0..torquers.len())
            .filter(|&i| torquers[i].max_torque.is_some())
            .collect();
        let torquer = match &r.torquer {
            Some(n) => {
                let Some(i) = torquers.iter().position(|t| &t.name == n.get_ref()) else {
                    let names: Vec<String> =
                        torquers.iter().map(|t| format!("`{}`", t.name)).collect();
                    return Err(self.at(
                        ErrorKind::Name,
                        n.span(),
                        format!("{who}: there is no torquer named `{}`", n.get_ref()),
                        format!("name one of the torquers: {}", names.join(", ")),
                    ));
                };
                if torquers[i].max_torque.is_none() {
                    return Err(self.at(
                        ErrorKind::Missing,
                        n.span(),
                        format!(
                            "{who}: torquer `{}` has no `max_torque`, the limit the design needs",
                            torquers[i].name
                        ),
                        format!(
                            "add `max_torque = 100.0` (N m) to the `[[torquer]]` named `{}`",
                            torquers[i].name
                        ),
                    ));
                }
                i
            }
            None => match limited.as_slice() {
                [i] => *i,
                [] => {
                    return Err(self.at(
                        ErrorKind::Missing,
                        m.span(),
                        format!("{who}: no torquer has a `max_torque`, the limit the design needs"),
                        "add `max_torque = 100.0` (N m) to the `[[torquer]]` to design",
                    ))
                }
                _ => {
                    return Err(self.at(
                        ErrorKind::Missing,
                        m.span(),
                        format!(
                            "{who}: {} torquers have a `max_torque`; the design shapes one",
                            limited.len()
                        ),
                        format!(
                            "name it, e.g. `torquer = \"{}\"`",
                            torquers[limited[0]].name
                        ),
                    ))
                }
            },
        };
        let count = |field: &str, v: &S<i64>| -> Result<usize> {
            let x = *v.get_ref();
            if (1..=8).contains(&x) {
                Ok(x as usize)
            } else {
                Err(self.at(
                    ErrorKind::Value,
                    v.span(),
                    format!("{who}: `{field}` must be a whole number from 1 to 8, got {x}"),
                    format!("e.g. `{field} = 2`"),
                ))
            }
        };
        let switches = r
            .switches
            .as_ref()
            .map(|v| count("switches", v))
            .transpose()?;
        let max_switches = r
            .max_switches
            .as_ref()
            .map(|v| count("max_switches", v))
            .transpose()?
            .unwrap_or(4);
        if r.target.is_empty() {
            return Err(self.at(
                ErrorKind::Missing,
                m.span(),
                format!("{who}: no `[[maneuver.target]]`"),
                hint("target"),
            ));
        }
        let mut targets: Vec<ManeuverTarget> = Vec::new();
        for t in &r.target {
            let rt = t.get_ref();
            let who = "`[[maneuver.target]]`";
            let body = find_body(who, &rt.body, t.span())?;
            if targets.iter().any(|x| x.body == body) {
                return Err(self.at(
                    ErrorKind::Name,
                    rt.body.as_ref().map_or(t.span(), |b| b.span()),
                    format!("{who}: a second target for the same body"),
                    "merge the two targets into one",
                ));
            }
            let theta = self.angles(who, &rt.theta, &rt.theta_deg)?;
            let omega = rt
                .omega
                .as_ref()
                .map(|w| self.vec3(who, "omega", w))
                .transpose()?;
            if theta.is_none() && omega.is_none() {
                return Err(self.at(ErrorKind::Missing, t.span(), format!("{who}: the target of this body gives neither `theta_deg` (or `theta`) nor `omega`"), "add `theta_deg = [0.0, 0.0, 41.0]` or `omega = [0.0, 0.0, 0.0]`"));
            }
            targets.push(ManeuverTarget { body, theta, omega });
        }
        Ok(Maneuver {
            torquer,
            targets,
            at_rest: r.at_rest.as_ref().is_none_or(|a| *a.get_ref()),
            switches,
            max_switches,
        })
    }
}
