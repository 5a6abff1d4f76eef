//! Checks of single values: present, finite, positive, lists of the right length, vectors,
//! unit axes, angles in rad or deg, names; and values no run can honour.

use super::*;

impl Cx<'_> {
    /// A value no run can honour ([`crate::limits::Refusal`]), at `span` in table `who`.
    pub(super) fn refused(
        &self,
        who: &str,
        span: Range<usize>,
        why: crate::limits::Refusal,
    ) -> ModelError {
        self.at(
            ErrorKind::Value,
            span,
            format!("{who}: {}", why.what),
            why.fix,
        )
    }

    pub(super) fn required<'r, T>(
        &self,
        who: &str,
        field: &str,
        v: &'r Option<S<T>>,
        table: Range<usize>,
    ) -> Result<&'r S<T>> {
        v.as_ref().ok_or_else(|| {
            self.at(
                ErrorKind::Missing,
                table,
                format!("{who}: missing `{field}`"),
                hint(field),
            )
        })
    }

    pub(super) fn finite(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be finite, got {x}"),
                hint(field),
            ))
        }
    }

    pub(super) fn positive(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = self.finite(who, field, v)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be positive, got {x}"),
                hint(field),
            ))
        }
    }

    pub(super) fn non_negative(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = self.finite(who, field, v)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must not be negative, got {x}"),
                hint(field),
            ))
        }
    }

    pub(super) fn list(
        &self,
        who: &str,
        field: &str,
        v: &S<Vec<f64>>,
        n: usize,
    ) -> Result<Vec<f64>> {
        let xs = v.get_ref();
        if xs.len() != n {
            return Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must have {n} elements, got {}", xs.len()),
                hint(field),
            ));
        }
        if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
            return Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be finite, got {x}"),
                hint(field),
            ));
        }
        Ok(xs.clone())
    }

    pub(super) fn vec3(&self, who: &str, field: &str, v: &S<Vec<f64>>) -> Result<Vector3<f64>> {
        let xs = self.list(who, field, v, 3)?;
        Ok(Vector3::new(xs[0], xs[1], xs[2]))
    }

    /// 1-2-3 angles given as `theta` (rad) or `theta_deg` (deg), at most one of them.
    pub(super) fn angles(
        &self,
        who: &str,
        theta: &Option<S<Vec<f64>>>,
        theta_deg: &Option<S<Vec<f64>>>,
    ) -> Result<Option<Vector3<f64>>> {
        match (theta, theta_deg) {
            (Some(_), Some(d)) => Err(self.at(
                ErrorKind::Value,
                d.span(),
                format!("{who}: give either `theta` (rad) or `theta_deg` (deg), not both"),
                "remove one of them",
            )),
            (Some(t), None) => Ok(Some(self.vec3(who, "theta", t)?)),
            (None, Some(d)) => Ok(Some(self.vec3(who, "theta_deg", d)? * (PI / 180.0))),
            (None, None) => Ok(None),
        }
    }

    pub(super) fn unit(&self, who: &str, field: &str, v: &S<Vec<f64>>) -> Result<Vector3<f64>> {
        let x = self.vec3(who, field, v)?;
        let n = x.norm();
        if n > 0.0 && n.is_finite() {
            Ok(x / n)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be a nonzero vector"),
                hint(field),
            ))
        }
    }

    pub(super) fn check_name(&self, role: &str, v: &S<String>) -> Result<String> {
        let s = v.get_ref();
        let mut chars = s.chars();
        let ok = chars.next().is_some_and(|c| c.is_ascii_alphabetic())
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
        if ok {
            Ok(s.clone())
        } else {
            Err(self.at(
                ErrorKind::Name,
                v.span(),
                format!("{role} name \"{s}\" must start with a letter and contain only letters, digits and `_` (it becomes a CSV column prefix)"),
                hint("name"),
            ))
        }
    }
}
