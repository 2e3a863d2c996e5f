//! The second half of parsing: the raw syntax checked against the language's rules (every name
//! declared once and before its use, only the supported functions with their arities, numbers
//! where numbers belong, dynamics for every state) and turned into a [`Definition`]. Apart from
//! the grammar, which only reads tokens.

use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{BinOp, Expr as SynExpr, Ident, Lit, LitStr, UnOp};

use super::{
    Constant, Definition, DefinitionError, Expr, FUNCTIONS, Item, Observed, Parameter, RawModel,
    RawParameter, Sampled, Variable,
};

fn number(e: &SynExpr) -> Result<f64, DefinitionError> {
    match e {
        SynExpr::Lit(l) => match &l.lit {
            Lit::Float(f) => f
                .base10_parse()
                .map_err(|_| DefinitionError::at(f.span(), "not a number")),
            Lit::Int(i) => i
                .base10_parse::<i64>()
                .map(|v| v as f64)
                .map_err(|_| DefinitionError::at(i.span(), "not a number")),
            other => Err(DefinitionError::at(other.span(), "expected a number")),
        },
        SynExpr::Path(p) if p.path.is_ident("inf") => Ok(f64::INFINITY),
        SynExpr::Unary(u) if matches!(u.op, UnOp::Neg(_)) => Ok(-number(&u.expr)?),
        other => Err(DefinitionError::at(other.span(), "expected a number")),
    }
}

/// Names visible in expressions, with what declared them.
#[derive(Default)]
struct Scope {
    names: Vec<(String, &'static str, Span)>,
}

impl Scope {
    fn declare(&mut self, name: &Ident, kind: &'static str) -> Result<(), DefinitionError> {
        let text = name.to_string();
        if let Some((_, other, at)) = self.names.iter().find(|(n, _, _)| *n == text) {
            let at = at.start();
            return Err(DefinitionError::at(
                name.span(),
                format!(
                    "duplicate name `{text}`: already declared as {other} at line {}",
                    at.line
                ),
            ));
        }
        if FUNCTIONS.iter().any(|(f, _)| *f == text) || text == "inf" {
            return Err(DefinitionError::at(
                name.span(),
                format!("`{text}` is reserved"),
            ));
        }
        self.names.push((text, kind, name.span()));
        Ok(())
    }

    fn contains(&self, name: &str) -> bool {
        self.names.iter().any(|(n, _, _)| n == name)
    }
}

fn convert(e: &SynExpr, scope: &Scope) -> Result<Expr, DefinitionError> {
    Ok(match e {
        SynExpr::Lit(_) => Expr::Number(number(e)?),
        SynExpr::Paren(p) => convert(&p.expr, scope)?,
        SynExpr::Group(g) => convert(&g.expr, scope)?,
        SynExpr::Path(p) => {
            let Some(ident) = p.path.get_ident() else {
                return Err(DefinitionError::at(p.span(), "expected a plain name"));
            };
            let name = ident.to_string();
            if !scope.contains(&name) {
                return Err(DefinitionError::at(
                    ident.span(),
                    format!("unknown symbol `{name}`"),
                ));
            }
            Expr::Name(name)
        }
        SynExpr::Unary(u) => match u.op {
            UnOp::Neg(_) => Expr::Neg(Box::new(convert(&u.expr, scope)?)),
            _ => return Err(DefinitionError::at(u.span(), "unsupported operator")),
        },
        SynExpr::Binary(b) => {
            let op = match b.op {
                BinOp::Add(_) => '+',
                BinOp::Sub(_) => '-',
                BinOp::Mul(_) => '*',
                BinOp::Div(_) => '/',
                _ => {
                    return Err(DefinitionError::at(
                        b.op.span(),
                        "unsupported operator: use + - * / and pow(x, y)",
                    ));
                }
            };
            Expr::Binary(
                op,
                Box::new(convert(&b.left, scope)?),
                Box::new(convert(&b.right, scope)?),
            )
        }
        SynExpr::Call(c) => {
            let SynExpr::Path(p) = &*c.func else {
                return Err(DefinitionError::at(
                    c.func.span(),
                    "expected a function name",
                ));
            };
            let name = p
                .path
                .get_ident()
                .map(|i| i.to_string())
                .unwrap_or_default();
            let Some((_, arity)) = FUNCTIONS.iter().find(|(f, _)| *f == name) else {
                let known: Vec<&str> = FUNCTIONS.iter().map(|(f, _)| *f).collect();
                return Err(DefinitionError::at(
                    c.func.span(),
                    format!(
                        "unsupported function `{name}`; supported: {}",
                        known.join(", ")
                    ),
                ));
            };
            if c.args.len() != *arity {
                return Err(DefinitionError::at(
                    c.span(),
                    format!(
                        "`{name}` takes {arity} argument{}, found {}",
                        if *arity == 1 { "" } else { "s" },
                        c.args.len()
                    ),
                ));
            }
            let args = c
                .args
                .iter()
                .map(|a| convert(a, scope))
                .collect::<Result<_, _>>()?;
            Expr::Call(name, args)
        }
        other => {
            return Err(DefinitionError::at(
                other.span(),
                "unsupported expression: use numbers, names, + - * /, parentheses and function calls",
            ));
        }
    })
}

impl RawModel {
    pub(super) fn validate(self) -> Result<Definition, DefinitionError> {
        let mut scope = Scope::default();
        let mut def = Definition {
            name: self.name.to_string(),
            doc: self.doc,
            states: Vec::new(),
            inputs: Vec::new(),
            parameters: Vec::new(),
            constants: Vec::new(),
            lets: Vec::new(),
            dynamics: Vec::new(),
            outputs: Vec::new(),
        };
        let mut state_spans = Vec::new();
        let mut dynamics: Vec<Option<Expr>> = Vec::new();
        let mut output_names: Vec<String> = Vec::new();
        let variable = |name: &Ident, unit: &LitStr, doc: &str| Variable {
            name: name.to_string(),
            unit: unit.value(),
            doc: doc.to_owned(),
            observed: Observed::Always,
            sampled: Sampled::Instant,
        };
        for item in &self.items {
            match item {
                Item::State(name, unit, doc) => {
                    scope.declare(name, "a state")?;
                    def.states.push(variable(name, unit, doc));
                    state_spans.push(name.span());
                    dynamics.push(None);
                }
                Item::Input(name, unit, doc, sampled) => {
                    scope.declare(name, "an input")?;
                    def.inputs.push(Variable {
                        sampled: *sampled,
                        ..variable(name, unit, doc)
                    });
                }
                Item::Param(raw) => {
                    let RawParameter {
                        name,
                        unit,
                        doc,
                        initial,
                        lower,
                        upper,
                    } = &**raw;
                    scope.declare(name, "a parameter")?;
                    let (initial_value, lo, hi) =
                        (number(initial)?, number(lower)?, number(upper)?);
                    if lo >= hi || initial_value < lo || initial_value > hi {
                        return Err(DefinitionError::at(
                            name.span(),
                            format!(
                                "parameter `{name}` needs lower < upper and its initial guess within: {initial_value} in [{lo}, {hi}]"
                            ),
                        ));
                    }
                    def.parameters.push(Parameter {
                        name: name.to_string(),
                        unit: unit.value(),
                        doc: doc.clone(),
                        initial: initial_value,
                        lower: lo,
                        upper: hi,
                    });
                }
                Item::Const(name, unit, doc, value) => {
                    scope.declare(name, "a constant")?;
                    def.constants.push(Constant {
                        name: name.to_string(),
                        unit: unit.value(),
                        doc: doc.clone(),
                        default: number(value)?,
                    });
                }
                Item::Let(name, e) => {
                    let e = convert(e, &scope)?;
                    scope.declare(name, "a `let` binding")?;
                    def.lets.push((name.to_string(), e));
                }
                Item::Dot(name, e) => {
                    let text = name.to_string();
                    let Some(i) = def.states.iter().position(|s| s.name == text) else {
                        return Err(DefinitionError::at(
                            name.span(),
                            format!("`dot {text}`: `{text}` is not a state declared above"),
                        ));
                    };
                    if dynamics[i].is_some() {
                        return Err(DefinitionError::at(
                            name.span(),
                            format!("duplicate dynamics for state `{text}`"),
                        ));
                    }
                    dynamics[i] = Some(convert(e, &scope)?);
                }
                Item::Output(name, unit, doc, observed, e) => {
                    let text = name.to_string();
                    if output_names.contains(&text) {
                        return Err(DefinitionError::at(
                            name.span(),
                            format!("duplicate output `{text}`"),
                        ));
                    }
                    output_names.push(text);
                    let e = convert(e, &scope)?;
                    let v = Variable {
                        observed: *observed,
                        ..variable(name, unit, doc)
                    };
                    def.outputs.push((v, e));
                }
            }
        }
        for (i, d) in dynamics.into_iter().enumerate() {
            match d {
                Some(d) => def.dynamics.push(d),
                None => {
                    return Err(DefinitionError::at(
                        state_spans[i],
                        format!(
                            "state `{}` has no dynamics: add `dot {} = ...;`",
                            def.states[i].name, def.states[i].name
                        ),
                    ));
                }
            }
        }
        if def.states.is_empty() {
            return Err(DefinitionError::at(
                self.name.span(),
                "a model needs at least one state",
            ));
        }
        if def.outputs.is_empty() {
            return Err(DefinitionError::at(
                self.name.span(),
                "a model needs at least one output",
            ));
        }
        Ok(def)
    }
}
