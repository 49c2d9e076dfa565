//! [`Value`], a loosely typed tree (what JSON text or Python objects hold before the schema
//! types them), and how values look in messages ([`show`], [`fmt_float`]: numbers as
//! Python's `repr`).

use std::fmt;

use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use super::Refusal;

/// A loosely typed value: what a JSON text or a Python object holds, before the schema
/// gives it a type. Floats keep NaN and infinities (so that they can be refused by key).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Int(i128),
    /// An integer beyond `i128`: its decimal text and its nearest float, where there is one.
    BigInt {
        text: String,
        float: Option<f64>,
    },
    Float(f64),
    Str(String),
    List(Vec<Value>),
    /// Entries in the order given; keys are strings but for odd inputs.
    Table(Vec<(Value, Value)>),
    /// Anything else, as its text (the bindings pass Python's `repr`).
    Other(String),
}

impl Value {
    /// Parses JSON text (floats bit-exact: serde_json's `float_roundtrip`). Integers beyond
    /// the 64-bit range come as floats, as serde_json reads them.
    ///
    /// # Errors
    /// The text is not JSON: `scenario: invalid JSON: ...`.
    pub fn from_json(text: &str) -> Result<Value, Refusal> {
        serde_json::from_str(text).map_err(|e| Refusal::new("scenario", format!("invalid JSON: {e}")))
    }

    /// The entry `name` of a table (`None` for a missing entry or a value that is no table).
    pub fn entry(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Table(entries) => {
                entries.iter().find(|(k, _)| matches!(k, Value::Str(s) if s == name)).map(|(_, v)| v)
            }
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(ValueVisitor)
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Int(i128::from(v)))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::Int(i128::from(v)))
    }
    fn visit_i128<E>(self, v: i128) -> Result<Value, E> {
        Ok(Value::Int(v))
    }
    fn visit_u128<E>(self, v: u128) -> Result<Value, E> {
        Ok(i128::try_from(v).map_or_else(|_| Value::BigInt { text: v.to_string(), float: Some(v as f64) }, Value::Int))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(Value::Float(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::Str(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::Str(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        Value::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element()? {
            items.push(v);
        }
        Ok(Value::List(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut entries = Vec::new();
        while let Some((k, v)) = map.next_entry::<String, Value>()? {
            entries.push((Value::Str(k), v));
        }
        Ok(Value::Table(entries))
    }
}

/// How a [`Value`] of any key looks in a message: one line of at most 80 characters, numbers
/// as Python's `repr` writes them ([`fmt_float`]), strings in double quotes (JSON), `true`,
/// `false` and `null` as in TOML and JSON, lists `[1, 2.5]`, tables `{"l": 0.11}`.
pub fn show(value: &Value) -> String {
    let mut text = String::new();
    write_value(&mut text, value);
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if text.chars().count() <= 80 { text } else { text.chars().take(77).chain("...".chars()).collect() }
}

fn write_value(out: &mut String, value: &Value) {
    match value {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Int(i) => out.push_str(&i.to_string()),
        Value::BigInt { text, .. } | Value::Other(text) => out.push_str(text),
        Value::Float(x) => out.push_str(&fmt_float(*x)),
        Value::Str(s) => out.push_str(&json_string(s)),
        Value::List(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_value(out, item);
            }
            out.push(']');
        }
        Value::Table(entries) => {
            out.push('{');
            for (i, (k, v)) in entries.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_value(out, k);
                out.push_str(": ");
                write_value(out, v);
            }
            out.push('}');
        }
    }
}

/// A string in double quotes with JSON's escapes (non-ASCII kept).
pub fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| format!("{s:?}"))
}

/// A float as Python's `repr` writes it: the shortest digits that read back to the same
/// float, `1.0` rather than `1`, exponents below 1e-4 and from 1e16 on (`1e-05`, `1e+16`),
/// `inf`, `-inf`, `nan`.
pub fn fmt_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    // Rust's `{:e}` gives the shortest round-trip digits too: only the layout differs.
    let exp_form = format!("{:e}", x.abs());
    let (mantissa, exponent) = exp_form.split_once('e').unwrap_or((&exp_form, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let sign = if x < 0.0 { "-" } else { "" };
    let point = exponent + 1; // digits before the decimal point
    let n = digits.len() as i32;
    let body = if !(-4 < point && point <= 16) {
        let (first, rest) = digits.split_at(1);
        let fraction = if rest.is_empty() { String::new() } else { format!(".{rest}") };
        format!("{first}{fraction}e{}{:02}", if exponent < 0 { '-' } else { '+' }, exponent.abs())
    } else if point <= 0 {
        format!("0.{}{digits}", "0".repeat((-point) as usize))
    } else if point >= n {
        format!("{digits}{}.0", "0".repeat((point - n) as usize))
    } else {
        let (whole, fraction) = digits.split_at(point as usize);
        format!("{whole}.{fraction}")
    };
    format!("{sign}{body}")
}

/// 1e6 as Python's `{:g}` writes it (`1e+06`), as the messages always said.
pub fn python_g(x: f64) -> String {
    let text = format!("{x:e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let e: i32 = exponent.parse().unwrap_or(0);
            format!("{mantissa}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        }
        None => text,
    }
}
