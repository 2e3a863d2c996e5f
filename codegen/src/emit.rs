//! Rust emission of lowered functions and of a model's `Model` implementation.

use std::collections::BTreeSet;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::graph::Graph;
use crate::model::{Function, ModelGraph};
use crate::parse::{DefinitionError, Observed, Sampled, Variable};
use crate::tape::{Instr, OpCount, Operand};

/// Names the generated code uses itself; a model symbol with one of them gets a `_` suffix.
const RESERVED: &[&str] = &[
    "x", "u", "p", "c", "v", "f", "g", "dfdx", "dfdu", "dfdp", "dgdx", "dgdp", "out",
];

fn local_name(graph: &Graph, symbol: u32) -> Ident {
    let name = graph.symbol_name(symbol);
    let is_temp =
        name.len() > 1 && name.starts_with('t') && name[1..].chars().all(|c| c.is_ascii_digit());
    if RESERVED.contains(&name) || is_temp {
        format_ident!("{}_", name)
    } else {
        format_ident!("{}", name)
    }
}

fn float(v: f64) -> TokenStream {
    if v == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if v == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else if v < 0.0 {
        let l = Literal::f64_unsuffixed(-v);
        quote!(-#l)
    } else {
        let l = Literal::f64_unsuffixed(v);
        quote!(#l)
    }
}

fn operand(graph: &Graph, o: Operand) -> TokenStream {
    match o {
        Operand::Input(s) => {
            let i = local_name(graph, s);
            quote!(#i)
        }
        Operand::Const(c) => float(c),
        Operand::Temp(t) => {
            let i = format_ident!("t{}", t);
            quote!(#i)
        }
    }
}

fn instruction(graph: &Graph, i: &Instr) -> TokenStream {
    let o = |x: &Operand| operand(graph, *x);
    match i {
        Instr::Add(a, b) => {
            let (a, b) = (o(a), o(b));
            quote!(#a + #b)
        }
        Instr::Sub(a, b) => {
            let (a, b) = (o(a), o(b));
            quote!(#a - #b)
        }
        Instr::Mul(a, b) => {
            let (a, b) = (o(a), o(b));
            quote!(#a * #b)
        }
        Instr::Div(a, b) => {
            let (a, b) = (o(a), o(b));
            quote!(#a / #b)
        }
        Instr::Neg(a) => {
            let a = o(a);
            quote!(-#a)
        }
        Instr::Call(f, a) => {
            let a = o(a);
            // The language's function names are `f64`'s method names.
            let name = Ident::new(f.name(), Span::call_site());
            quote!(f64::#name(#a))
        }
        Instr::Sqrt(a) => {
            let a = o(a);
            quote!(f64::sqrt(#a))
        }
        Instr::Powi(a, n) => {
            let a = o(a);
            let n = Literal::i32_unsuffixed(*n);
            quote!(f64::powi(#a, #n))
        }
        Instr::Powf(a, b) => {
            let (a, b) = (o(a), o(b));
            quote!(f64::powf(#a, #b))
        }
        Instr::Atan2(y, x) => {
            let (y, x) = (o(y), o(x));
            quote!(f64::atan2(#y, #x))
        }
    }
}

/// The doc line with a function's operation count.
pub fn ops_line(c: &OpCount) -> String {
    format!(
        "Operations: {} additions, {} multiplications, {} divisions, {} calls ({} total).",
        c.adds,
        c.muls,
        c.divs,
        c.calls,
        c.total()
    )
}

/// A generated function as Rust.
pub fn function(graph: &Graph, f: &Function) -> TokenStream {
    let used: BTreeSet<u32> = f
        .tape
        .instrs
        .iter()
        .flat_map(|i| match i {
            Instr::Add(a, b)
            | Instr::Sub(a, b)
            | Instr::Mul(a, b)
            | Instr::Div(a, b)
            | Instr::Powf(a, b)
            | Instr::Atan2(a, b) => vec![*a, *b],
            Instr::Neg(a) | Instr::Call(_, a) | Instr::Sqrt(a) | Instr::Powi(a, _) => vec![*a],
        })
        .chain(f.tape.outputs.iter().map(|s| s.value))
        .filter_map(|o| match o {
            Operand::Input(s) => Some(s),
            _ => None,
        })
        .collect();
    let mut docs = vec![f.doc.clone(), String::new()];
    let mut params = Vec::new();
    let mut prologue = Vec::new();
    for a in &f.arguments {
        let names: Vec<&str> = a.symbols.iter().map(|s| graph.symbol_name(*s)).collect();
        docs.push(format!(
            "- `{}`: {} `[{}]`",
            a.name,
            a.what,
            names.join(", ")
        ));
        let n = Literal::usize_unsuffixed(a.symbols.len());
        let arg = if a.symbols.iter().any(|s| used.contains(s)) {
            format_ident!("{}", a.name)
        } else {
            format_ident!("_{}", a.name)
        };
        params.push(quote!(#arg: &[f64]));
        if a.symbols.iter().any(|s| used.contains(s)) {
            let message = format!("`{}` holds {} {}", a.name, a.symbols.len(), a.what);
            prologue.push(quote!(let #arg: &[f64; #n] = #arg.try_into().expect(#message);));
            for (k, s) in a.symbols.iter().enumerate() {
                if used.contains(s) {
                    let local = local_name(graph, *s);
                    let k = Literal::usize_unsuffixed(k);
                    prologue.push(quote!(let #local = #arg[#k];));
                }
            }
        }
    }
    for out in &f.outputs {
        docs.push(format!("- `{}` (out): {}", out.name, out.what));
        let name = format_ident!("{}", out.name);
        let n = Literal::usize_unsuffixed(out.len);
        let message = format!("`{}` holds {} entries", out.name, out.len);
        params.push(quote!(#name: &mut [f64]));
        prologue.push(quote!(let #name: &mut [f64; #n] = #name.try_into().expect(#message);));
    }
    docs.push(String::new());
    docs.push(ops_line(&f.op_count()));
    let body = f.tape.instrs.iter().enumerate().map(|(k, i)| {
        let t = format_ident!("t{}", k);
        let e = instruction(graph, i);
        quote!(let #t = #e;)
    });
    let mut stores = Vec::new();
    let mut slot = 0;
    for out in &f.outputs {
        let name = format_ident!("{}", out.name);
        for k in 0..out.len {
            let s = f.tape.outputs[slot];
            let k = Literal::usize_unsuffixed(k);
            slot += 1;
            let value = operand(graph, s.value);
            stores.push(if s.negated {
                quote!(#name[#k] = -#value;)
            } else {
                quote!(#name[#k] = #value;)
            });
        }
    }
    let name = format_ident!("{}", f.name);
    let docs = docs.iter().map(|d| {
        let d = format!(" {d}");
        quote!(#[doc = #d])
    });
    quote! {
        #(#docs)*
        pub fn #name(#(#params),*) {
            #(#prologue)*
            #(#body)*
            #(#stores)*
        }
    }
}

/// `ski_euler` → `SkiEuler`.
pub fn struct_name(model: &str) -> String {
    model
        .split('_')
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The generated Rust of one model: its module of functions and metadata, and its
/// `crate::Model` implementation.
pub struct GeneratedModel {
    pub name: String,
    pub struct_name: String,
    pub tokens: TokenStream,
    pub functions: Vec<(&'static str, OpCount)>,
}

impl GeneratedModel {
    /// The code formatted as a file, as the snapshots pin it.
    pub fn pretty(&self) -> String {
        prettyplease::unparse(&syn::parse2(self.tokens.clone()).expect("generated code parses"))
    }
}

/// Parses, builds, lowers and emits a definition.
pub fn generate_model(source: &str) -> Result<GeneratedModel, DefinitionError> {
    let mut m = ModelGraph::from_source(source)?;
    let functions = m.functions();
    let graph = &m.graph;
    let d = &m.definition;
    let module = format_ident!("{}", d.name);
    let ty = format_ident!("{}", struct_name(&d.name));
    let variables = |vs: Vec<&Variable>| {
        let items = vs.iter().map(|v| {
            let (n, u, doc) = (&v.name, &v.unit, &v.doc);
            let observed = match v.observed {
                Observed::Always => quote!(crate::Observed::Always),
                Observed::AtRest => quote!(crate::Observed::AtRest),
                Observed::Disturbed => quote!(crate::Observed::Disturbed),
                Observed::Pseudo { value, every, std } => {
                    let (value, every, std) = (float(value), float(every), float(std));
                    quote!(crate::Observed::Pseudo { value: #value, every: #every, std: #std })
                }
            };
            let sampled = match v.sampled {
                Sampled::Instant => quote!(crate::Sampled::Instant),
                Sampled::MeanBefore => quote!(crate::Sampled::MeanBefore),
            };
            quote!(crate::Variable {
                name: #n,
                unit: #u,
                doc: #doc,
                observed: #observed,
                sampled: #sampled
            })
        });
        let len = Literal::usize_unsuffixed(vs.len());
        quote!([crate::Variable; #len] = [#(#items),*])
    };
    let states = variables(d.states.iter().collect());
    let inputs = variables(d.inputs.iter().collect());
    let outputs = variables(d.outputs.iter().map(|(v, _)| v).collect());
    let parameters = d.parameters.iter().map(|p| {
        let (n, u, doc) = (&p.name, &p.unit, &p.doc);
        let (lo, hi, init) = (float(p.lower), float(p.upper), float(p.initial));
        quote!(crate::Parameter { name: #n, unit: #u, doc: #doc, lower: #lo, upper: #hi, initial: #init })
    });
    let n_parameters = Literal::usize_unsuffixed(d.parameters.len());
    let constants = d.constants.iter().map(|c| {
        let (n, u, doc, v) = (&c.name, &c.unit, &c.doc, float(c.default));
        quote!(crate::Constant { name: #n, unit: #u, doc: #doc, default: #v })
    });
    let n_constants = Literal::usize_unsuffixed(d.constants.len());
    let infos = functions.iter().map(|f| {
        let c = f.op_count();
        let (name, adds, muls, divs, calls) = (f.name, c.adds, c.muls, c.divs, c.calls);
        quote!(crate::FunctionInfo { name: #name, ops: crate::OpCount { adds: #adds, muls: #muls, divs: #divs, calls: #calls } })
    });
    let n_functions = Literal::usize_unsuffixed(functions.len());
    let bodies = functions.iter().map(|f| function(graph, f));
    let name = &d.name;
    let doc = &d.doc;
    let module_doc = format!(" Generated from the definition of `{name}`: {doc}");
    let struct_doc = format!(" {doc}");
    let tokens = quote! {
        #[doc = #module_doc]
        #[allow(clippy::approx_constant, clippy::too_many_arguments, clippy::excessive_precision, clippy::unreadable_literal)]
        pub mod #module {
            pub static STATES: #states;
            pub static INPUTS: #inputs;
            pub static OUTPUTS: #outputs;
            pub static PARAMETERS: [crate::Parameter; #n_parameters] = [#(#parameters),*];
            pub static CONSTANTS: [crate::Constant; #n_constants] = [#(#constants),*];
            pub static FUNCTIONS: [crate::FunctionInfo; #n_functions] = [#(#infos),*];
            #(#bodies)*
        }

        #[doc = #struct_doc]
        #[derive(Debug, Clone, Copy, Default)]
        pub struct #ty;

        impl crate::Model for #ty {
            fn name(&self) -> &'static str { #name }
            fn doc(&self) -> &'static str { #doc }
            fn states(&self) -> &'static [crate::Variable] { &#module::STATES }
            fn inputs(&self) -> &'static [crate::Variable] { &#module::INPUTS }
            fn parameters(&self) -> &'static [crate::Parameter] { &#module::PARAMETERS }
            fn constants(&self) -> &'static [crate::Constant] { &#module::CONSTANTS }
            fn outputs(&self) -> &'static [crate::Variable] { &#module::OUTPUTS }
            fn functions(&self) -> &'static [crate::FunctionInfo] { &#module::FUNCTIONS }
            fn f(&self, at: &crate::Point, f: &mut [f64]) { #module::f(at.x, at.u, at.p, at.c, f) }
            fn dfdx(&self, at: &crate::Point, out: &mut [f64]) { #module::dfdx(at.x, at.u, at.p, at.c, out) }
            fn dfdu(&self, at: &crate::Point, out: &mut [f64]) { #module::dfdu(at.x, at.u, at.p, at.c, out) }
            fn dfdp(&self, at: &crate::Point, out: &mut [f64]) { #module::dfdp(at.x, at.u, at.p, at.c, out) }
            fn g(&self, at: &crate::Point, g: &mut [f64]) { #module::g(at.x, at.u, at.p, at.c, g) }
            fn dgdx(&self, at: &crate::Point, out: &mut [f64]) { #module::dgdx(at.x, at.u, at.p, at.c, out) }
            fn dgdp(&self, at: &crate::Point, out: &mut [f64]) { #module::dgdp(at.x, at.u, at.p, at.c, out) }
            fn d2fdxdx(&self, at: &crate::Point, out: &mut [f64]) { #module::d2fdxdx(at.x, at.u, at.p, at.c, out) }
            fn d2fdxdp(&self, at: &crate::Point, out: &mut [f64]) { #module::d2fdxdp(at.x, at.u, at.p, at.c, out) }
            fn d2fdudx(&self, at: &crate::Point, out: &mut [f64]) { #module::d2fdudx(at.x, at.u, at.p, at.c, out) }
            fn d2fdudp(&self, at: &crate::Point, out: &mut [f64]) { #module::d2fdudp(at.x, at.u, at.p, at.c, out) }
            fn d2gdxdx(&self, at: &crate::Point, out: &mut [f64]) { #module::d2gdxdx(at.x, at.u, at.p, at.c, out) }
            fn d2gdxdp(&self, at: &crate::Point, out: &mut [f64]) { #module::d2gdxdp(at.x, at.u, at.p, at.c, out) }
            fn step(&self, at: &crate::Point, out: crate::StepOutputs) {
                #module::step(at.x, at.u, at.p, at.c, out.f, out.g, out.dfdx, out.dfdu, out.dfdp, out.dgdx, out.dgdp)
            }
            fn dynamics(&self, at: &crate::Point, out: crate::DynamicsOutputs) {
                #module::dynamics(at.x, at.u, at.p, at.c, out.f, out.dfdx, out.dfdu, out.dfdp)
            }
            fn dynamics_second(&self, at: &crate::Point, out: crate::DynamicsOutputs, second: crate::SecondOutputs) {
                #module::dynamics_second(
                    at.x, at.u, at.p, at.c, out.f, out.dfdx, out.dfdu, out.dfdp,
                    second.d2fdxdx, second.d2fdxdp, second.d2fdudx, second.d2fdudp,
                )
            }
            fn dfdx_dx_along(&self, at: &crate::Point, v: &[f64], out: &mut [f64]) {
                #module::dfdx_dx_along(at.x, at.u, at.p, at.c, v, out)
            }
        }
    };
    Ok(GeneratedModel {
        name: d.name.clone(),
        struct_name: struct_name(&d.name),
        tokens,
        functions: functions.iter().map(|f| (f.name, f.op_count())).collect(),
    })
}

/// The registry of all models, after their code.
pub fn registry(models: &[GeneratedModel]) -> TokenStream {
    let types = models.iter().map(|m| format_ident!("{}", m.struct_name));
    let n = Literal::usize_unsuffixed(models.len());
    quote! {
        /// Every model compiled from `models/defs/`, in file-name order.
        pub static MODELS: [&dyn crate::Model; #n] = [#(&#types),*];

        /// The model named `name` in its definition.
        pub fn by_name(name: &str) -> Option<&'static dyn crate::Model> {
            MODELS.iter().copied().find(|m| m.name() == name)
        }
    }
}
