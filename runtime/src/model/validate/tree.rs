//! The tree of bodies: parents exist, exactly one root, no cycle; the bodies in DFS pre-order.

use super::*;

impl Cx<'_> {
    /// The parents (declaration indices) after checking the tree: parents exist, no body is its
    /// own ancestor, exactly one root.
    pub(super) fn tree_parents(&self, bodies: &[Checked]) -> Result<Vec<Option<usize>>> {
        let names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let mut parents = Vec::with_capacity(bodies.len());
        for (d, b) in bodies.iter().enumerate() {
            let who = format!("body `{}`", b.name);
            parents.push(match &b.raw.get_ref().parent {
                None => None,
                Some(p) => {
                    let n = p.get_ref();
                    match names.iter().position(|x| x == n) {
                        Some(i) if i == d => {
                            return Err(self.at(ErrorKind::Tree, p.span(), format!("{who} is its own parent"), "name another body as `parent`, or remove `parent` if this is the root"));
                        }
                        Some(i) => Some(i),
                        None => {
                            return Err(self.at(ErrorKind::Name, p.span(), format!("{who}: parent `{n}` is not a body of this model"), name_fix(n, &names)));
                        }
                    }
                }
            });
        }
        let roots: Vec<usize> = (0..bodies.len())
            .filter(|&d| parents[d].is_none())
            .collect();
        if roots.len() > 1 {
            let first = &bodies[roots[0]];
            let line = line_column(self.text, first.raw.span().start).0;
            return Err(self.at(ErrorKind::Tree, bodies[roots[1]].raw.span(), format!("body `{}` has no `parent`, but body `{}` (line {line}) is already the root; a model has exactly one root", bodies[roots[1]].name, first.name), format!("give body `{}` a parent, e.g. `parent = \"{}\"`", bodies[roots[1]].name, first.name)));
        }
        // Bodies not reached from the root hang from a cycle: walk up from the first one.
        let reached = match roots.first() {
            Some(&r) => {
                let mut seen = vec![false; bodies.len()];
                for &d in &dfs_order(&parents) {
                    seen[d] = true;
                }
                seen[r] = true;
                seen
            }
            None => vec![false; bodies.len()],
        };
        if let Some(start) = (0..bodies.len()).find(|&d| !reached[d]) {
            let mut path = vec![start];
            let mut d = start;
            while let Some(p) = parents[d] {
                if let Some(k) = path.iter().position(|&x| x == p) {
                    path.drain(..k);
                    break;
                }
                path.push(p);
                d = p;
            }
            // `path` is now the cycle, child to parent; report it at its first-declared member.
            let first = *path.iter().min().unwrap_or(&start);
            let k = path.iter().position(|&x| x == first).unwrap_or(0);
            path.rotate_left(k);
            let chain = path
                .iter()
                .chain(std::iter::once(&first))
                .map(|&d| format!("`{}`", bodies[d].name))
                .collect::<Vec<_>>()
                .join(" -> ");
            let span = bodies[first]
                .raw
                .get_ref()
                .parent
                .as_ref()
                .map_or(bodies[first].raw.span(), |p| p.span());
            return Err(match roots.first() {
                None => self.at(ErrorKind::Tree, span, format!("no root body: every body has a `parent`, and the parents form a cycle {chain}"), "remove `parent` from the body that should be the root"),
                Some(&r) => self.at(ErrorKind::Tree, span, format!("body `{}`: the parents form a cycle {chain}, not connected to the root `{}`", bodies[first].name, bodies[r].name), format!("give one body of the cycle a parent outside it, e.g. `parent = \"{}\"`", bodies[r].name)),
            });
        }
        Ok(parents)
    }
}

/// DFS pre-order (declaration indices) from the first root, children in declaration order.
pub(super) fn dfs_order(parents: &[Option<usize>]) -> Vec<usize> {
    let Some(root) = parents.iter().position(|p| p.is_none()) else {
        return Vec::new();
    };
    let mut children = vec![Vec::new(); parents.len()];
    for (d, p) in parents.iter().enumerate() {
        if let Some(p) = p {
            children[*p].push(d);
        }
    }
    let mut order = Vec::with_capacity(parents.len());
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        order.push(d);
        stack.extend(children[d].iter().rev());
    }
    order
}
