//! Factoring of sums of products: `a*x + a*y` → `a*(x + y)`.
//!
//! Applied after the graph has shared its common subexpressions, so a pulled-out sum often
//! turns out to be a node the model needs anyway (the factored derivative of a rate is the
//! rate of another state). Whether factoring pays off depends on what else the function
//! computes; [`crate::model::lower_with_factoring`] keeps it per output only where the tape gets cheaper.

use std::collections::HashMap;

use crate::graph::{Graph, Id, Node};

/// A base that may be pulled out, and whether its exponents are negative.
type Candidate = (Id, bool);
/// A term using a candidate: its index and the exponent there.
type Use = (usize, f64);

impl Graph {
    /// `e` with every sum factored greedily, the factor shared by most terms first.
    pub fn factor(&mut self, e: Id, memo: &mut HashMap<Id, Id>) -> Id {
        if let Some(&f) = memo.get(&e) {
            return f;
        }
        let rebuilt = match self.node(e).clone() {
            Node::Const(_) | Node::Symbol(_) => e,
            Node::Add(ts) => {
                let ts: Vec<Id> = ts.iter().map(|t| self.factor(*t, memo)).collect();
                self.factor_terms(ts)
            }
            Node::Mul(fs) => {
                let fs: Vec<Id> = fs.iter().map(|f| self.factor(*f, memo)).collect();
                self.mul(&fs)
            }
            Node::Pow(b, x) => {
                let b = self.factor(b, memo);
                let x = self.factor(x, memo);
                self.pow(b, x)
            }
            Node::Call(func, a) => {
                let a = self.factor(a, memo);
                self.call(func, a)
            }
            Node::Atan2(y, x) => {
                let y = self.factor(y, memo);
                let x = self.factor(x, memo);
                self.atan2(y, x)
            }
        };
        memo.insert(e, rebuilt);
        rebuilt
    }

    /// The powers `(base, exponent)` of a term's non-constant factors.
    fn term_powers(&self, t: Id) -> Vec<(Id, f64)> {
        let factor_power = |f: Id| match self.node(f) {
            Node::Pow(b, x) => match self.as_const(*x) {
                Some(x) => (*b, x),
                None => (f, 1.0),
            },
            _ => (f, 1.0),
        };
        match self.node(t) {
            Node::Const(_) => Vec::new(),
            Node::Mul(fs) => fs
                .iter()
                .filter(|f| self.as_const(**f).is_none())
                .map(|f| factor_power(*f))
                .collect(),
            _ => vec![factor_power(t)],
        }
    }

    fn factor_terms(&mut self, mut terms: Vec<Id>) -> Id {
        loop {
            // For every base with exponents of one sign: the terms that contain it.
            let mut candidates: Vec<(Candidate, Vec<Use>)> = Vec::new();
            for (i, t) in terms.iter().enumerate() {
                for (base, x) in self.term_powers(*t) {
                    let key = (base, x < 0.0);
                    match candidates.iter_mut().find(|(k, _)| *k == key) {
                        Some((_, uses)) => uses.push((i, x)),
                        None => candidates.push((key, vec![(i, x)])),
                    }
                }
            }
            let best = candidates
                .into_iter()
                .filter(|(_, uses)| uses.len() >= 2)
                .max_by(|a, b| {
                    a.1.len()
                        .cmp(&b.1.len())
                        .then_with(|| self.order(b.0.0, a.0.0))
                        .then_with(|| b.0.1.cmp(&a.0.1))
                });
            let Some(((base, negative), uses)) = best else {
                break;
            };
            let pulled = uses
                .iter()
                .map(|(_, x)| x.abs())
                .fold(f64::INFINITY, f64::min);
            let pulled = if negative { -pulled } else { pulled };
            let pulled = self.constant(pulled);
            let factor = self.pow(base, pulled);
            let inverse = self.powi(factor, -1);
            let mut inner = Vec::with_capacity(uses.len());
            for (i, _) in uses.iter().rev() {
                let t = terms.remove(*i);
                inner.push(self.mul(&[t, inverse]));
            }
            inner.reverse();
            let inner = self.factor_terms(inner);
            terms.push(self.mul(&[factor, inner]));
        }
        self.add(&terms)
    }
}

#[cfg(test)]
mod tests {
    use crate::graph::Graph;
    use std::collections::HashMap;

    #[test]
    fn common_factor_is_pulled_out() {
        let mut g = Graph::new();
        let (a, x, y) = (g.symbol("a"), g.symbol("x"), g.symbol("y"));
        let ax = g.mul(&[a, x]);
        let ay = g.mul(&[a, y]);
        let e = g.add(&[ax, ay]);
        let f = g.factor(e, &mut HashMap::new());
        let xy = g.add(&[x, y]);
        assert_eq!(f, g.mul(&[a, xy]));
    }

    #[test]
    fn lowest_power_is_pulled_out() {
        let mut g = Graph::new();
        let (a, x, y) = (g.symbol("a"), g.symbol("x"), g.symbol("y"));
        let a2 = g.powi(a, 2);
        let a3 = g.powi(a, 3);
        let t1 = g.mul(&[a2, x]);
        let t2 = g.mul(&[a3, y]);
        let e = g.add(&[t1, t2]);
        let f = g.factor(e, &mut HashMap::new());
        assert_eq!(g.display(f), "a^2*(x + a*y)");
        let point = [1.3, -0.4, 2.2];
        assert!((g.eval(&[e], &point)[0] - g.eval(&[f], &point)[0]).abs() < 1e-14);
    }
}
