//! The model definition language, parsed with `syn`.
//!
//! ```text
//! /// What the model is for.
//! model planar_heading {
//!     /// Heading of the body.
//!     state heading: "rad";
//!     input rate: "rad/s";
//!     param rate_bias: "rad/s" = 0.0 in [-0.5, 0.5];
//!     const field: "uT" = 50.0;
//!     let omega = rate - rate_bias;
//!     dot heading = omega;
//!     output heading: "rad" = heading;
//!     output field_x: "uT" = field * cos(heading);
//! }
//! ```
//! `let` bindings may use everything declared before them; `dot` gives each state's time
//! derivative; outputs are a namespace of their own. Mistakes are errors that carry the line and
//! column of the offending token.

mod validate;

use proc_macro2::Span;
use syn::parse::{Parse, ParseStream};
use syn::spanned::Spanned;
use syn::{Attribute, Expr as SynExpr, Ident, Lit, LitStr, Token, UnOp, braced, bracketed};

mod kw {
    syn::custom_keyword!(model);
    syn::custom_keyword!(state);
    syn::custom_keyword!(input);
    syn::custom_keyword!(param);
    syn::custom_keyword!(output);
    syn::custom_keyword!(dot);
}

/// A declared state, input or output.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub unit: String,
    pub doc: String,
    /// Where an output is measured (always [`Observed::Always`] for states and inputs).
    pub observed: Observed,
    /// What an input's sample stands for (always [`Sampled::Instant`] for states and outputs).
    pub sampled: Sampled,
}

/// What an input's sample stands for: by default the value at its time stamp, interpolated
/// linearly between samples; `#[sampled(mean_before)]` before an `input` makes it the mean over
/// the interval that ends at its time stamp, held over that interval, as a rate gyro's (and an
/// accelerometer's) filtered reading is and as strapdown integration reads it. The two put the
/// estimate half a sample apart in time, which no sensor's data can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampled {
    /// The value at the sample's time, linear between samples.
    #[default]
    Instant,
    /// The mean over the interval before the sample.
    MeanBefore,
}

/// Where an output is measured: `#[observed(at_rest)]` before an `output` limits it to the
/// recording's rest windows (its static windows), for a sensor whose model holds only at rest,
/// such as an accelerometer read as gravity; `#[observed(disturbed)]` measures it everywhere,
/// with a noise of its own in each noise class, for a sensor whose model holds exactly at rest
/// and approximately in motion (the accelerometer of a slowly moving body);
/// `#[observed(pseudo(value = 0.0, every = 1.0, std = 0.5))]` is no sensor's: the output is read
/// as `value` once per `every` seconds with a known σ `std`, a bound on a state the sensors do not
/// observe (the position of a body that stays where it is, give or take `std`, integrated from
/// its accelerometer).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Observed {
    /// Wherever the recording has a value.
    #[default]
    Always,
    /// Only in the rest windows.
    AtRest,
    /// Everywhere, with its noise estimated per noise class.
    Disturbed,
    /// A pseudo reading `value` (in the output's unit) once per `every` seconds, σ `std`.
    Pseudo { value: f64, every: f64, std: f64 },
}

impl Observed {
    /// The name in `#[observed(...)]`.
    pub fn name(self) -> &'static str {
        match self {
            Observed::Always => "always",
            Observed::AtRest => "at_rest",
            Observed::Disturbed => "disturbed",
            Observed::Pseudo { .. } => "pseudo",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub initial: f64,
    pub lower: f64,
    pub upper: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub default: f64,
}

/// Functions the language accepts, with their arity.
pub const FUNCTIONS: &[(&str, usize)] = &[
    ("sin", 1),
    ("cos", 1),
    ("tan", 1),
    ("asin", 1),
    ("acos", 1),
    ("atan", 1),
    ("atan2", 2),
    ("sqrt", 1),
    ("exp", 1),
    ("ln", 1),
    ("abs", 1),
    ("pow", 2),
];

/// A validated expression: every name is declared, every call is supported.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Number(f64),
    Name(String),
    Neg(Box<Expr>),
    Binary(char, Box<Expr>, Box<Expr>),
    Call(String, Vec<Expr>),
}

/// A parsed and validated definition.
#[derive(Debug, Clone, PartialEq)]
pub struct Definition {
    pub name: String,
    pub doc: String,
    pub states: Vec<Variable>,
    pub inputs: Vec<Variable>,
    pub parameters: Vec<Parameter>,
    pub constants: Vec<Constant>,
    /// `let` bindings in order of declaration.
    pub lets: Vec<(String, Expr)>,
    /// The time derivative of each state, in the order of `states`.
    pub dynamics: Vec<Expr>,
    pub outputs: Vec<(Variable, Expr)>,
}

/// A mistake in a definition, with the position of the offending token (1-based line,
/// 0-based column as `syn` reports it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{line}:{}: {message}", column + 1)]
pub struct DefinitionError {
    pub message: String,
    pub line: usize,
    pub column: usize,
    /// Length of the offending token on its line, at least 1.
    pub width: usize,
}

impl DefinitionError {
    fn at(span: Span, message: impl Into<String>) -> Self {
        let start = span.start();
        let end = span.end();
        let width = if end.line == start.line {
            end.column.saturating_sub(start.column).max(1)
        } else {
            1
        };
        DefinitionError {
            message: message.into(),
            line: start.line,
            column: start.column,
            width,
        }
    }

    /// `path:line:column: error: message`, the source line and a caret under the token.
    pub fn render(&self, path: &str, source: &str) -> String {
        let text = source
            .lines()
            .nth(self.line.saturating_sub(1))
            .unwrap_or("");
        format!(
            "{path}:{}:{}: error: {}\n   |\n{:>3}| {text}\n   | {}{}",
            self.line,
            self.column + 1,
            self.message,
            self.line,
            " ".repeat(self.column),
            "^".repeat(self.width)
        )
    }
}

impl From<syn::Error> for DefinitionError {
    fn from(e: syn::Error) -> Self {
        DefinitionError::at(e.span(), e.to_string())
    }
}

/// Parses and validates a definition.
pub fn parse_definition(source: &str) -> Result<Definition, DefinitionError> {
    let raw: RawModel = syn::parse_str(source)?;
    raw.validate()
}

struct RawModel {
    doc: String,
    name: Ident,
    items: Vec<Item>,
}

struct RawParameter {
    name: Ident,
    unit: LitStr,
    doc: String,
    initial: SynExpr,
    lower: SynExpr,
    upper: SynExpr,
}

enum Item {
    State(Ident, LitStr, String),
    Input(Ident, LitStr, String, Sampled),
    Param(Box<RawParameter>),
    Const(Ident, LitStr, String, SynExpr),
    Let(Ident, SynExpr),
    Dot(Ident, SynExpr),
    Output(Ident, LitStr, String, Observed, SynExpr),
}

/// The doc comment of an item that takes no attribute.
fn doc_of(attrs: &[Attribute]) -> syn::Result<String> {
    let a = attributes(attrs)?;
    a.refuse_observed()?;
    a.refuse_sampled()?;
    Ok(a.doc)
}

/// What `#[sampled(...)]` holds: `instant` or `mean_before`.
fn parse_sampled(input: ParseStream) -> syn::Result<Sampled> {
    let which: Ident = input.parse().map_err(|e| {
        syn::Error::new(e.span(), "`sampled` takes one of `instant`, `mean_before`")
    })?;
    match which.to_string().as_str() {
        "instant" => Ok(Sampled::Instant),
        "mean_before" => Ok(Sampled::MeanBefore),
        other => Err(syn::Error::new(
            which.span(),
            format!("`sampled({other})`: expected `instant` or `mean_before`"),
        )),
    }
}

/// What `#[observed(...)]` holds: `at_rest`, `disturbed`, `always` or
/// `pseudo(value = …, every = …, std = …)`.
fn parse_observed(input: ParseStream) -> syn::Result<Observed> {
    let which: Ident = input.parse().map_err(|e| {
        syn::Error::new(
            e.span(),
            "`observed` takes one of `at_rest`, `disturbed`, `always`, `pseudo(...)`",
        )
    })?;
    if which == "pseudo" {
        let args;
        syn::parenthesized!(args in input);
        let mut values = [None; 3];
        let keys = ["value", "every", "std"];
        while !args.is_empty() {
            let key: Ident = args.parse()?;
            let slot = keys.iter().position(|k| key == k).ok_or_else(|| {
                syn::Error::new(
                    key.span(),
                    format!("`pseudo({key} = …)`: expected `value`, `every` or `std`"),
                )
            })?;
            args.parse::<Token![=]>()?;
            let (number, span) = parse_number(&args)?;
            let positive = slot == 0 || number > 0.0;
            if !(number.is_finite() && positive) {
                return Err(syn::Error::new(
                    span,
                    format!(
                        "`{key}` must be a finite number{}",
                        if slot == 0 { "" } else { " above 0" }
                    ),
                ));
            }
            values[slot] = Some(number);
            if !args.is_empty() {
                args.parse::<Token![,]>()?;
            }
        }
        return match values {
            [Some(value), Some(every), Some(std)] => Ok(Observed::Pseudo { value, every, std }),
            _ => Err(syn::Error::new(
                which.span(),
                "`pseudo(...)` needs `value`, `every` (s) and `std`",
            )),
        };
    }
    [Observed::Always, Observed::AtRest, Observed::Disturbed]
        .into_iter()
        .find(|o| which == o.name())
        .ok_or_else(|| {
            syn::Error::new(
                which.span(),
                format!(
                    "`observed({which})`: expected `at_rest`, `disturbed`, `always` or `pseudo(...)`"
                ),
            )
        })
}

/// A literal number, possibly negated, with its position.
fn parse_number(input: ParseStream) -> syn::Result<(f64, Span)> {
    let negative: Option<Token![-]> = input.parse()?;
    let lit: Lit = input.parse()?;
    let value = match &lit {
        Lit::Float(f) => f.base10_parse::<f64>()?,
        Lit::Int(i) => i.base10_parse::<f64>()?,
        _ => return Err(syn::Error::new(lit.span(), "expected a number")),
    };
    Ok((if negative.is_some() { -value } else { value }, lit.span()))
}

/// An item's doc comment and attributes, each attribute with its position.
struct Attributes {
    doc: String,
    observed: Option<(Observed, proc_macro2::Span)>,
    sampled: Option<(Sampled, proc_macro2::Span)>,
}

impl Attributes {
    fn refuse_observed(&self) -> syn::Result<()> {
        misplaced(
            self.observed.map(|(_, span)| span),
            "`#[observed(...)]` belongs before an `output`",
        )
    }

    fn refuse_sampled(&self) -> syn::Result<()> {
        misplaced(
            self.sampled.map(|(_, span)| span),
            "`#[sampled(...)]` belongs before an `input`",
        )
    }
}

/// The error at an attribute (if there is one) that this item does not take.
fn misplaced(span: Option<proc_macro2::Span>, message: &str) -> syn::Result<()> {
    span.map_or(Ok(()), |span| Err(syn::Error::new(span, message)))
}

/// Reads `#[name(...)]` into `slot` with `parse`, refusing a second one.
fn once<T>(
    slot: &mut Option<(T, proc_macro2::Span)>,
    a: &Attribute,
    parse: fn(ParseStream) -> syn::Result<T>,
    name: &str,
) -> syn::Result<()> {
    let value = a.parse_args_with(parse)?;
    if slot.is_some() {
        return Err(syn::Error::new(
            a.span(),
            format!("duplicate `#[{name}(...)]`"),
        ));
    }
    *slot = Some((value, a.span()));
    Ok(())
}

/// The doc comment and the `#[observed(...)]` and `#[sampled(...)]` attributes of an item.
fn attributes(attrs: &[Attribute]) -> syn::Result<Attributes> {
    let mut lines = Vec::new();
    let (mut observed, mut sampled) = (None, None);
    for a in attrs {
        if a.path().is_ident("observed") {
            once(&mut observed, a, parse_observed, "observed")?;
            continue;
        }
        if a.path().is_ident("sampled") {
            once(&mut sampled, a, parse_sampled, "sampled")?;
            continue;
        }
        if !a.path().is_ident("doc") {
            return Err(syn::Error::new(
                a.span(),
                "only doc comments, `#[observed(...)]` before an `output` and `#[sampled(...)]` \
                 before an `input` are allowed here",
            ));
        }
        if let syn::Meta::NameValue(nv) = &a.meta
            && let SynExpr::Lit(syn::ExprLit {
                lit: Lit::Str(s), ..
            }) = &nv.value
        {
            lines.push(s.value().trim().to_owned());
        }
    }
    Ok(Attributes {
        doc: lines.join(" ").trim().to_owned(),
        observed,
        sampled,
    })
}

impl Parse for RawModel {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let doc = doc_of(&input.call(Attribute::parse_outer)?)?;
        input.parse::<kw::model>()?;
        let name: Ident = input.parse()?;
        let body;
        braced!(body in input);
        let mut items = Vec::new();
        while !body.is_empty() {
            items.push(parse_item(&body)?);
        }
        if !input.is_empty() {
            return Err(input.error("unexpected text after the model's closing brace"));
        }
        Ok(RawModel { doc, name, items })
    }
}

fn parse_unit(input: ParseStream) -> syn::Result<LitStr> {
    input.parse::<Token![:]>()?;
    input.parse()
}

fn parse_item(input: ParseStream) -> syn::Result<Item> {
    let attrs = input.call(Attribute::parse_outer)?;
    let look = input.lookahead1();
    if look.peek(kw::output) {
        let a = attributes(&attrs)?;
        a.refuse_sampled()?;
        let (doc, observed) = (a.doc, a.observed);
        input.parse::<kw::output>()?;
        let name = input.parse()?;
        let unit = parse_unit(input)?;
        input.parse::<Token![=]>()?;
        let item = Item::Output(
            name,
            unit,
            doc,
            observed.map_or(Observed::Always, |(o, _)| o),
            input.parse()?,
        );
        input.parse::<Token![;]>()?;
        return Ok(item);
    }
    if look.peek(kw::input) {
        let a = attributes(&attrs)?;
        a.refuse_observed()?;
        input.parse::<kw::input>()?;
        let name = input.parse()?;
        let sampled = a.sampled.map_or(Sampled::Instant, |(s, _)| s);
        let item = Item::Input(name, parse_unit(input)?, a.doc, sampled);
        input.parse::<Token![;]>()?;
        return Ok(item);
    }
    let doc = doc_of(&attrs)?;
    let item = if look.peek(kw::state) {
        input.parse::<kw::state>()?;
        let name = input.parse()?;
        Item::State(name, parse_unit(input)?, doc)
    } else if look.peek(kw::param) {
        input.parse::<kw::param>()?;
        let name = input.parse()?;
        let unit = parse_unit(input)?;
        input.parse::<Token![=]>()?;
        let initial = parse_number_expr(input)?;
        input.parse::<Token![in]>()?;
        let range;
        bracketed!(range in input);
        let lower = parse_number_expr(&range)?;
        range.parse::<Token![,]>()?;
        let upper = parse_number_expr(&range)?;
        if !range.is_empty() {
            return Err(range.error("expected `]` after the upper bound"));
        }
        Item::Param(Box::new(RawParameter {
            name,
            unit,
            doc,
            initial,
            lower,
            upper,
        }))
    } else if look.peek(Token![const]) {
        input.parse::<Token![const]>()?;
        let name = input.parse()?;
        let unit = parse_unit(input)?;
        input.parse::<Token![=]>()?;
        Item::Const(name, unit, doc, parse_number_expr(input)?)
    } else if look.peek(Token![let]) {
        input.parse::<Token![let]>()?;
        let name = input.parse()?;
        input.parse::<Token![=]>()?;
        Item::Let(name, input.parse()?)
    } else if look.peek(kw::dot) {
        input.parse::<kw::dot>()?;
        let name = input.parse()?;
        input.parse::<Token![=]>()?;
        Item::Dot(name, input.parse()?)
    } else {
        return Err(look.error());
    };
    input.parse::<Token![;]>()?;
    Ok(item)
}

/// A number, possibly negated, as bounds and defaults are written (`-0.5`, `1e-3`, `inf`).
fn parse_number_expr(input: ParseStream) -> syn::Result<SynExpr> {
    let negative: Option<Token![-]> = input.parse()?;
    let e: SynExpr = if input.peek(Ident) {
        let i: Ident = input.parse()?;
        syn::parse_quote!(#i)
    } else {
        SynExpr::Lit(input.parse()?)
    };
    Ok(match negative {
        Some(minus) => SynExpr::Unary(syn::ExprUnary {
            attrs: Vec::new(),
            op: UnOp::Neg(minus),
            expr: Box::new(e),
        }),
        None => e,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
/// A heading model.
model heading {
    /// The heading.
    state psi: "rad";
    input rate: "rad/s";
    param bias: "rad/s" = 0.0 in [-0.5, 0.5];
    const field: "uT" = 50;
    let omega = rate - bias;
    dot psi = omega;
    output psi: "rad" = psi;
    output field_x: "uT" = field * cos(psi);
}
"#;

    fn error_of(src: &str) -> DefinitionError {
        parse_definition(src).expect_err("definition should be rejected")
    }

    #[test]
    fn parses_a_definition() {
        let d = parse_definition(GOOD).unwrap();
        assert_eq!(d.name, "heading");
        assert_eq!(d.doc, "A heading model.");
        assert_eq!(d.states[0].doc, "The heading.");
        assert_eq!(d.parameters[0].lower, -0.5);
        assert_eq!(d.constants[0].default, 50.0);
        assert_eq!(d.lets.len(), 1);
        assert_eq!(d.outputs[1].0.unit, "uT");
        assert_eq!(
            d.dynamics[0],
            Expr::Name("omega".to_owned()),
            "dynamics refer to the let binding"
        );
    }

    #[test]
    fn an_output_can_be_limited_to_the_rest_windows() {
        let src = GOOD.replace(
            "    output field_x",
            "    /// The field, read at rest.\n    #[observed(at_rest)]\n    output field_x",
        );
        let d = parse_definition(&src).unwrap();
        assert_eq!(d.outputs[0].0.observed, Observed::Always);
        assert_eq!(d.outputs[1].0.observed, Observed::AtRest);
        assert_eq!(d.outputs[1].0.doc, "The field, read at rest.");
        let e = error_of(&GOOD.replace(
            "    output field_x",
            "    #[observed(moving)] output field_x",
        ));
        assert_eq!(
            e.message,
            "`observed(moving)`: expected `at_rest`, `disturbed`, `always` or `pseudo(...)`"
        );
        assert_eq!((e.line, e.column + 1), (12, 16));
        let e = error_of(&GOOD.replace("    input rate", "    #[observed(at_rest)] input rate"));
        assert_eq!(e.message, "`#[observed(...)]` belongs before an `output`");
        let e = error_of(&GOOD.replace("    output psi", "    #[inline] output psi"));
        assert!(e.message.starts_with("only doc comments"), "{}", e.message);
    }

    #[test]
    fn an_output_can_be_a_pseudo_reading_at_a_rate() {
        let with = |attr: &str| GOOD.replace("    output psi", &format!("    {attr} output psi"));
        let d = parse_definition(&with(
            "#[observed(pseudo(value = -0.5, every = 2, std = 1e-2))]",
        ))
        .unwrap();
        assert_eq!(
            d.outputs[0].0.observed,
            Observed::Pseudo {
                value: -0.5,
                every: 2.0,
                std: 0.01
            }
        );
        let e = error_of(&with("#[observed(pseudo(value = 0.0, every = 1.0))]"));
        assert_eq!(
            e.message,
            "`pseudo(...)` needs `value`, `every` (s) and `std`"
        );
        let e = error_of(&with(
            "#[observed(pseudo(value = 0.0, every = 0, std = 1.0))]",
        ));
        assert_eq!(e.message, "`every` must be a finite number above 0");
        assert_eq!((e.line, e.column + 1), (11, 44));
        let e = error_of(&with(
            "#[observed(pseudo(value = 0.0, rate = 1.0, std = 1.0))]",
        ));
        assert_eq!(
            e.message,
            "`pseudo(rate = …)`: expected `value`, `every` or `std`"
        );
    }

    #[test]
    fn an_input_can_be_sampled_as_the_mean_before_its_sample() {
        let with =
            |attr: &str| GOOD.replace("    input rate", &format!("    {attr}\n    input rate"));
        let d = parse_definition(&with("/// The gyro.\n    #[sampled(mean_before)]")).unwrap();
        assert_eq!(d.inputs[0].sampled, Sampled::MeanBefore);
        assert_eq!(d.inputs[0].doc, "The gyro.");
        assert_eq!(
            parse_definition(GOOD).unwrap().inputs[0].sampled,
            Sampled::Instant
        );
        let d = parse_definition(&with("#[sampled(instant)]")).unwrap();
        assert_eq!(d.inputs[0].sampled, Sampled::Instant);
        let e = error_of(&with("#[sampled(averaged)]"));
        assert_eq!(
            e.message,
            "`sampled(averaged)`: expected `instant` or `mean_before`"
        );
        assert_eq!((e.line, e.column + 1), (6, 15));
        let e = error_of(&with("#[sampled(instant)] #[sampled(mean_before)]"));
        assert_eq!(e.message, "duplicate `#[sampled(...)]`");
        let e = error_of(&GOOD.replace("    output psi", "    #[sampled(mean_before)] output psi"));
        assert_eq!(e.message, "`#[sampled(...)]` belongs before an `input`");
        let e = error_of(&GOOD.replace("    state psi", "    #[sampled(mean_before)] state psi"));
        assert_eq!(e.message, "`#[sampled(...)]` belongs before an `input`");
    }

    #[test]
    fn unknown_symbol_points_at_it() {
        let e = error_of(&GOOD.replace("field * cos(psi)", "field * cos(phi)"));
        assert_eq!(e.message, "unknown symbol `phi`");
        assert_eq!((e.line, e.column + 1, e.width), (12, 40, 3));
    }

    #[test]
    fn duplicate_name_names_the_first_declaration() {
        let e = error_of(&GOOD.replace("input rate", "input psi"));
        assert_eq!(
            e.message,
            "duplicate name `psi`: already declared as a state at line 5"
        );
        assert_eq!(e.line, 6);
    }

    #[test]
    fn unsupported_function_is_rejected() {
        let e = error_of(&GOOD.replace("cos(psi)", "cosh(psi)"));
        assert!(
            e.message.starts_with("unsupported function `cosh`"),
            "{}",
            e.message
        );
        assert_eq!((e.line, e.column + 1, e.width), (12, 36, 4));
    }

    #[test]
    fn state_without_dynamics_is_rejected() {
        let e = error_of(&GOOD.replace("dot psi = omega;", ""));
        assert_eq!(
            e.message,
            "state `psi` has no dynamics: add `dot psi = ...;`"
        );
        assert_eq!((e.line, e.column + 1), (5, 11));
    }

    #[test]
    fn other_mistakes_are_rejected() {
        let cases = [
            (
                "dot psi = omega;",
                "dot rate = omega;",
                "`dot rate`: `rate` is not a state declared above",
            ),
            (
                "cos(psi)",
                "cos(psi, psi)",
                "`cos` takes 1 argument, found 2",
            ),
            (
                "let omega = rate - bias;",
                "let omega = rate - later;",
                "unknown symbol `later`",
            ),
            (
                "= 0.0 in [-0.5, 0.5]",
                "= 0.9 in [-0.5, 0.5]",
                "parameter `bias` needs lower < upper and its initial guess within: 0.9 in [-0.5, 0.5]",
            ),
            (
                "field * cos(psi)",
                "field % psi",
                "unsupported operator: use + - * / and pow(x, y)",
            ),
            (
                "output psi: \"rad\" = psi;",
                "output field_x: \"rad\" = psi;",
                "duplicate output `field_x`",
            ),
        ];
        for (from, to, message) in cases {
            let src = GOOD.replacen(from, to, 1);
            assert_eq!(error_of(&src).message, message, "for {to}");
        }
    }

    #[test]
    fn syntax_errors_carry_positions() {
        let e = error_of(&GOOD.replace("state psi: \"rad\";", "state psi \"rad\";"));
        assert_eq!(e.line, 5);
        assert!(e.message.contains("expected `:`"), "{}", e.message);
    }

    #[test]
    fn rendering_shows_the_line_and_a_caret() {
        let src = GOOD.replace("field * cos(psi)", "field * cos(phi)");
        let text = error_of(&src).render("defs/heading.model", &src);
        assert!(
            text.starts_with("defs/heading.model:12:40: error: unknown symbol `phi`"),
            "{text}"
        );
        assert!(
            text.ends_with(&format!("\n   | {}^^^", " ".repeat(39))),
            "{text}"
        );
    }
}
