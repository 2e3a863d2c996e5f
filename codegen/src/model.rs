//! A whole model: its definition built into one graph, and every generated function lowered.

use std::collections::HashMap;

use crate::graph::{Func, Graph, Id};
use crate::parse::{Definition, DefinitionError, Expr, parse_definition};
use crate::tape::{OpCount, Tape};

/// An argument of a generated function: a slice of symbols.
#[derive(Debug, Clone)]
pub struct Argument {
    pub name: &'static str,
    pub what: &'static str,
    pub symbols: Vec<u32>,
}

/// An output slice of a generated function.
#[derive(Debug, Clone)]
pub struct OutputArray {
    pub name: &'static str,
    pub what: String,
    pub len: usize,
}

/// One generated function, lowered.
#[derive(Debug, Clone)]
pub struct Function {
    pub name: &'static str,
    pub doc: String,
    pub arguments: Vec<Argument>,
    pub outputs: Vec<OutputArray>,
    pub tape: Tape,
}

impl Function {
    pub fn op_count(&self) -> OpCount {
        self.tape.op_count()
    }
}

/// A definition built into a graph, with the symbol indices of each argument group.
pub struct ModelGraph {
    pub graph: Graph,
    pub definition: Definition,
    pub states: Vec<u32>,
    pub inputs: Vec<u32>,
    pub parameters: Vec<u32>,
    pub constants: Vec<u32>,
    /// A state direction for [`ModelGraph::dfdx_dx_along`].
    pub direction: Vec<u32>,
    pub f: Vec<Id>,
    pub g: Vec<Id>,
}

impl ModelGraph {
    pub fn from_source(source: &str) -> Result<ModelGraph, DefinitionError> {
        Ok(ModelGraph::build(parse_definition(source)?))
    }

    pub fn build(definition: Definition) -> ModelGraph {
        let mut graph = Graph::new();
        let mut names: HashMap<String, Id> = HashMap::new();
        let mut declare = |graph: &mut Graph, name: &str| {
            let id = graph.symbol(name);
            names.insert(name.to_owned(), id);
            graph.as_symbol(id).expect("a symbol")
        };
        let d = &definition;
        let states: Vec<u32> = d
            .states
            .iter()
            .map(|v| declare(&mut graph, &v.name))
            .collect();
        let inputs: Vec<u32> = d
            .inputs
            .iter()
            .map(|v| declare(&mut graph, &v.name))
            .collect();
        let parameters: Vec<u32> = d
            .parameters
            .iter()
            .map(|v| declare(&mut graph, &v.name))
            .collect();
        let constants: Vec<u32> = d
            .constants
            .iter()
            .map(|v| declare(&mut graph, &v.name))
            .collect();
        let direction: Vec<u32> = d
            .states
            .iter()
            .map(|v| {
                let id = graph.symbol(&format!("v_{}", v.name));
                graph.as_symbol(id).expect("a symbol")
            })
            .collect();
        for (name, e) in &d.lets {
            let id = build_expr(&mut graph, &names, e);
            names.insert(name.clone(), id);
        }
        let f = d
            .dynamics
            .iter()
            .map(|e| build_expr(&mut graph, &names, e))
            .collect();
        let g = d
            .outputs
            .iter()
            .map(|(_, e)| build_expr(&mut graph, &names, e))
            .collect();
        ModelGraph {
            graph,
            definition,
            states,
            inputs,
            parameters,
            constants,
            direction,
            f,
            g,
        }
    }

    fn arguments(&self) -> Vec<Argument> {
        vec![
            Argument {
                name: "x",
                what: "states",
                symbols: self.states.clone(),
            },
            Argument {
                name: "u",
                what: "inputs",
                symbols: self.inputs.clone(),
            },
            Argument {
                name: "p",
                what: "parameters",
                symbols: self.parameters.clone(),
            },
            Argument {
                name: "c",
                what: "constants",
                symbols: self.constants.clone(),
            },
        ]
    }

    fn dfdx(&mut self) -> Vec<Id> {
        let (f, x) = (self.f.clone(), self.states.clone());
        self.graph.jacobian(&f, &x)
    }

    /// `(name, what, entries)` of every first-order block, in `step` order.
    fn first_order(&mut self) -> Vec<(&'static str, String, Vec<Id>)> {
        let (f, g) = (self.f.clone(), self.g.clone());
        let (x, u, p) = (
            self.states.clone(),
            self.inputs.clone(),
            self.parameters.clone(),
        );
        let (nx, nu, np, ny) = (x.len(), u.len(), p.len(), g.len());
        vec![
            ("f", format!("x' ({nx})"), f.clone()),
            ("g", format!("y ({ny})"), g.clone()),
            (
                "dfdx",
                format!("∂f/∂x ({nx}×{nx}, row-major)"),
                self.graph.jacobian(&f, &x),
            ),
            (
                "dfdu",
                format!("∂f/∂u ({nx}×{nu}, row-major)"),
                self.graph.jacobian(&f, &u),
            ),
            (
                "dfdp",
                format!("∂f/∂p ({nx}×{np}, row-major)"),
                self.graph.jacobian(&f, &p),
            ),
            (
                "dgdx",
                format!("∂g/∂x ({ny}×{nx}, row-major)"),
                self.graph.jacobian(&g, &x),
            ),
            (
                "dgdp",
                format!("∂g/∂p ({ny}×{np}, row-major)"),
                self.graph.jacobian(&g, &p),
            ),
        ]
    }

    /// `∂(jacobian)/∂symbols`, innermost index last.
    fn second_order(&mut self, jacobian: &[Id], symbols: &[u32]) -> Vec<Id> {
        self.graph.jacobian(jacobian, symbols)
    }

    /// `Σ_k ∂(∂f/∂x)/∂x_k · v_k`.
    pub fn dfdx_dx_along(&mut self) -> Vec<Id> {
        let dfdx = self.dfdx();
        let (x, v) = (self.states.clone(), self.direction.clone());
        dfdx.iter()
            .map(|e| {
                let terms: Vec<Id> = x
                    .iter()
                    .zip(&v)
                    .map(|(xk, vk)| {
                        let d = self.graph.derivative(*e, *xk);
                        let vk = self.graph.symbol_id(*vk);
                        self.graph.mul(&[d, vk])
                    })
                    .collect();
                self.graph.add(&terms)
            })
            .collect()
    }

    /// Every generated function of the model, lowered and optimised.
    pub fn functions(&mut self) -> Vec<Function> {
        let d = &self.definition;
        let (nx, np, ny) = (d.states.len(), d.parameters.len(), d.outputs.len());
        let first = self.first_order();
        let mut functions = Vec::new();
        for (name, what, entries) in &first {
            functions.push(self.function(
                name,
                format!("{what} of `{}`.", self.definition.name),
                self.arguments(),
                vec![(name, what.clone(), entries.clone())],
            ));
        }
        let block = |name: &str| first.iter().find(|b| b.0 == name).expect("block").2.clone();
        let (dfdx, dfdu, dgdx) = (block("dfdx"), block("dfdu"), block("dgdx"));
        let (x, p) = (self.states.clone(), self.parameters.clone());
        let nu = self.inputs.len();
        let second = [
            (
                "d2fdxdx",
                format!("∂(∂f/∂x)/∂x ({nx}×{nx}×{nx})"),
                self.second_order(&dfdx, &x),
            ),
            (
                "d2fdxdp",
                format!("∂(∂f/∂x)/∂p ({nx}×{nx}×{np})"),
                self.second_order(&dfdx, &p),
            ),
            (
                "d2fdudx",
                format!("∂(∂f/∂u)/∂x ({nx}×{nu}×{nx})"),
                self.second_order(&dfdu, &x),
            ),
            (
                "d2fdudp",
                format!("∂(∂f/∂u)/∂p ({nx}×{nu}×{np})"),
                self.second_order(&dfdu, &p),
            ),
            (
                "d2gdxdx",
                format!("∂(∂g/∂x)/∂x ({ny}×{nx}×{nx})"),
                self.second_order(&dgdx, &x),
            ),
            (
                "d2gdxdp",
                format!("∂(∂g/∂x)/∂p ({ny}×{nx}×{np})"),
                self.second_order(&dgdx, &p),
            ),
        ];
        // The RK4 stages call f with its first derivatives (the filter) and with its second
        // ones too (the sensitivity pass): one function each, sharing their subexpressions.
        let dynamics: Vec<(&'static str, String, Vec<Id>)> = first
            .iter()
            .filter(|b| ["f", "dfdx", "dfdu", "dfdp"].contains(&b.0))
            .map(|(n, w, e)| (*n, w.clone(), e.clone()))
            .collect();
        let dynamics_second: Vec<(&'static str, String, Vec<Id>)> = dynamics
            .iter()
            .cloned()
            .chain(
                second
                    .iter()
                    .filter(|b| b.0.starts_with("d2f"))
                    .map(|(n, w, e)| (*n, w.clone(), e.clone())),
            )
            .collect();
        for (name, what, entries) in second {
            functions.push(self.function(
                name,
                format!(
                    "{what} of `{}`, innermost index last.",
                    self.definition.name
                ),
                self.arguments(),
                vec![("out", what, entries)],
            ));
        }
        functions.push(self.function(
            "step",
            format!(
                "Everything the extended Kalman filter needs at one sample of `{}`, sharing subexpressions.",
                self.definition.name
            ),
            self.arguments(),
            first.iter().map(|(n, w, e)| (*n, w.clone(), e.clone())).collect(),
        ));
        functions.push(self.function(
            "dynamics",
            format!(
                "`f` and its first derivatives of `{}` in one call, sharing subexpressions: what an RK4 stage of the filter needs.",
                self.definition.name
            ),
            self.arguments(),
            dynamics,
        ));
        functions.push(self.function(
            "dynamics_second",
            format!(
                "`f` with its first and second derivatives of `{}` in one call, sharing subexpressions: what an RK4 stage of the sensitivity pass needs.",
                self.definition.name
            ),
            self.arguments(),
            dynamics_second,
        ));
        let along = self.dfdx_dx_along();
        let mut arguments = self.arguments();
        arguments.push(Argument {
            name: "v",
            what: "state direction",
            symbols: self.direction.clone(),
        });
        functions.push(self.function(
            "dfdx_dx_along",
            format!(
                "Σ_k ∂(∂f/∂x)/∂x_k · v_k ({nx}×{nx}, row-major) of `{}`: the change of the state Jacobian along `v`.",
                self.definition.name
            ),
            arguments,
            vec![("out", format!("({nx}×{nx})"), along)],
        ));
        functions
    }

    fn function(
        &mut self,
        name: &'static str,
        doc: String,
        arguments: Vec<Argument>,
        blocks: Vec<(&'static str, String, Vec<Id>)>,
    ) -> Function {
        let outputs = blocks
            .iter()
            .map(|(n, w, e)| OutputArray {
                name: n,
                what: w.clone(),
                len: e.len(),
            })
            .collect();
        let entries: Vec<Id> = blocks.into_iter().flat_map(|b| b.2).collect();
        let tape = lower_with_factoring(&mut self.graph, &entries);
        Function {
            name,
            doc,
            arguments,
            outputs,
            tape,
        }
    }

    /// The operation count of lowering `entries` together, as the README's comparisons need.
    pub fn count(&mut self, entries: &[Id]) -> OpCount {
        lower_with_factoring(&mut self.graph, entries).op_count()
    }

    /// The first-order blocks by name, for custom combinations.
    pub fn block(&mut self, name: &str) -> Vec<Id> {
        self.first_order()
            .into_iter()
            .find(|b| b.0 == name)
            .map(|b| b.2)
            .unwrap_or_default()
    }
}

/// Lowers `entries`, factoring each one only where that makes the whole tape cheaper.
pub fn lower_with_factoring(graph: &mut Graph, entries: &[Id]) -> Tape {
    let mut memo = HashMap::new();
    let factored: Vec<Id> = entries
        .iter()
        .map(|e| graph.factor(*e, &mut memo))
        .collect();
    let mut chosen = entries.to_vec();
    let mut best = Tape::lower(graph, &chosen);
    for _sweep in 0..2 {
        let mut improved = false;
        for i in 0..chosen.len() {
            if chosen[i] == factored[i] {
                continue;
            }
            let previous = chosen[i];
            chosen[i] = factored[i];
            let tape = Tape::lower(graph, &chosen);
            if tape.op_count().total() < best.op_count().total() {
                best = tape;
                improved = true;
            } else {
                chosen[i] = previous;
            }
        }
        if !improved {
            break;
        }
    }
    best
}

fn build_expr(graph: &mut Graph, names: &HashMap<String, Id>, e: &Expr) -> Id {
    match e {
        Expr::Number(v) => graph.constant(*v),
        Expr::Name(n) => names[n],
        Expr::Neg(a) => {
            let a = build_expr(graph, names, a);
            graph.neg(a)
        }
        Expr::Binary(op, a, b) => {
            let a = build_expr(graph, names, a);
            let b = build_expr(graph, names, b);
            match op {
                '+' => graph.add(&[a, b]),
                '-' => graph.sub(a, b),
                '*' => graph.mul(&[a, b]),
                '/' => graph.div(a, b),
                _ => unreachable!("the parser accepts + - * / only"),
            }
        }
        Expr::Call(name, args) => {
            let args: Vec<Id> = args.iter().map(|a| build_expr(graph, names, a)).collect();
            match name.as_str() {
                "sin" => graph.call(Func::Sin, args[0]),
                "cos" => graph.call(Func::Cos, args[0]),
                "tan" => graph.tan(args[0]),
                "asin" => graph.call(Func::Asin, args[0]),
                "acos" => graph.call(Func::Acos, args[0]),
                "atan" => graph.call(Func::Atan, args[0]),
                "atan2" => graph.atan2(args[0], args[1]),
                "sqrt" => graph.sqrt(args[0]),
                "exp" => graph.call(Func::Exp, args[0]),
                "ln" => graph.call(Func::Ln, args[0]),
                "abs" => graph.call(Func::Abs, args[0]),
                "pow" => graph.pow(args[0], args[1]),
                _ => unreachable!("the parser accepts known functions only"),
            }
        }
    }
}
