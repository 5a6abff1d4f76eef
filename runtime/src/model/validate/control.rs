//! `[control]`: the LQR weights (`[control.lqr]`) and the Kalman-Bucy observer
//! (`[control.observer]`).

use super::*;

impl Cx<'_> {
    /// `[control.lqr]`: required with `law = "lqr"`, refused with another law.
    pub(super) fn lqr_weights(
        &self,
        law: ControlLaw,
        c: &RawControl,
        control: Range<usize>,
        t_end: f64,
    ) -> Result<Option<LqrWeights>> {
        let who = "`[control.lqr]`";
        let Some(l) = &c.lqr else {
            if let Some(o) = &c.observer {
                return Err(self.at(
                    ErrorKind::Value,
                    o.span(),
                    "`[control.observer]` is given without `[control] law = \"lqr\"` and its \
                     `[control.lqr]` table: the observer's estimate feeds the LQR",
                    "set `law = \"lqr\"` in `[control]` with a `[control.lqr]` table, or remove \
                     the `[control.observer]` table",
                ));
            }
            if law == ControlLaw::Lqr {
                return Err(self.at(
                    ErrorKind::Missing,
                    control,
                    "`[control]`: `law = \"lqr\"` needs its weights in a `[control.lqr]` table",
                    hint("lqr"),
                ));
            }
            return Ok(None);
        };
        if law != ControlLaw::Lqr {
            return Err(self.at(
                ErrorKind::Value,
                l.span(),
                "`[control.lqr]` is given but `[control] law` is not \"lqr\"",
                "set `law = \"lqr\"` in `[control]`, or remove the `[control.lqr]` table",
            ));
        }
        let r = l.get_ref();
        let horizon = r
            .horizon
            .as_ref()
            .map(|h| self.positive(who, "horizon", h))
            .transpose()?;
        if let (Some(h), Some(hs)) = (horizon, &r.horizon) {
            if h > t_end {
                return Err(self.at(
                    ErrorKind::Value,
                    hs.span(),
                    format!("{who}: `horizon` {h} s is after the simulation's `t_end` {t_end} s"),
                    hint("horizon"),
                ));
            }
        }
        let step = r
            .step
            .as_ref()
            .map(|h| self.positive(who, "step", h))
            .transpose()?
            .unwrap_or(0.01);
        if let Some(ss) = &r.step {
            if step > 0.1 * horizon.unwrap_or(t_end) {
                return Err(self.at(
                    ErrorKind::Value,
                    ss.span(),
                    format!("{who}: `step` {step} s leaves fewer than 10 gains over the horizon"),
                    hint("lqr_step"),
                ));
            }
        }
        let tail = r
            .tail
            .as_ref()
            .map(|g| self.non_negative(who, "tail", g))
            .transpose()?
            .unwrap_or(0.0);
        let span = horizon.unwrap_or(t_end) + tail;
        if span / step > crate::limits::MAX_GAINS {
            // At the value that sets the count: the step if given, else the tail, else the table.
            let at = match (&r.step, &r.tail) {
                (Some(s), _) => s.span(),
                (None, Some(t)) => t.span(),
                (None, None) => l.span(),
            };
            return Err(self.refused(who, at, crate::limits::gains_refused(step, span)));
        }
        Ok(Some(LqrWeights {
            q_elastic: self.non_negative(
                who,
                "q_elastic",
                self.required(who, "q_elastic", &r.q_elastic, l.span())?,
            )?,
            q_rate: r
                .q_rate
                .as_ref()
                .map(|g| self.non_negative(who, "q_rate", g))
                .transpose()?
                .unwrap_or(0.0),
            r: self.positive(who, "r", self.required(who, "r", &r.r, l.span())?)?,
            horizon,
            feedforward: r.feedforward.as_ref().is_none_or(|e| *e.get_ref()),
            step,
            weighting: match r.weights.as_ref().map(|w| *w.get_ref()) {
                None | Some(RawLqrWeighting::Diagonal) => LqrWeighting::Diagonal,
                Some(RawLqrWeighting::Energy) => LqrWeighting::Energy,
            },
            tail,
            observer: c.observer.as_ref().map(|o| self.observer(o)).transpose()?,
        }))
    }

    /// `[control.observer]`: positive noise weights and covariance, a finite initial error.
    fn observer(&self, o: &S<RawObserver>) -> Result<ObserverSettings> {
        let who = "`[control.observer]`";
        let r = o.get_ref();
        let pos = |field: &str, v: &Option<S<f64>>, default: f64| -> Result<f64> {
            v.as_ref()
                .map(|g| self.positive(who, field, g))
                .transpose()
                .map(|x| x.unwrap_or(default))
        };
        let d = crate::limits::ObserverWeights::default();
        Ok(ObserverSettings {
            process: pos("process", &r.process, d.process)?,
            velocity_noise: pos("velocity_noise", &r.velocity_noise, d.velocity_noise)?,
            angle_noise: pos("angle_noise", &r.angle_noise, d.angle_noise)?,
            initial: pos("initial", &r.initial, d.initial)?,
            initial_error: r
                .initial_error
                .as_ref()
                .map(|g| self.finite(who, "initial_error", g))
                .transpose()?
                .unwrap_or(0.0),
        })
    }
}
