//! One key's value: read from a [`Value`] into its typed slot ([`set_leaf`]) and checked
//! against its rule ([`check_leaf`]), with the one line a bad value gets.

use super::{Facts, Kind, LeafMut, LeafRef, MAX_TEXT, Refusal, Rule, Value, fmt_float, python_g, show};
use crate::scenario::limits::MAX_HEADING;

/// Writes `value` into a key's slot: its type and length, and (with `rules`) its rule; `key`
/// names it in the refusal.
///
/// # Errors
/// The [`Refusal`] naming `key` (`key[i]` for a vector's component).
pub fn set_leaf(slot: LeafMut<'_>, facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<(), Refusal> {
    match slot {
        LeafMut::Float(x) => *x = float(facts, key, value, rules)?,
        LeafMut::Vector(xs) => {
            let Value::List(items) = value else {
                let n = xs.len();
                return Err(Refusal::new(key, format!("must be a list of {n} numbers (got {})", show(value))));
            };
            if items.len() != xs.len() {
                return Err(Refusal::new(key, format!("must have {} components (got {})", xs.len(), items.len())));
            }
            for (i, (x, item)) in xs.iter_mut().zip(items).enumerate() {
                *x = float(facts, &format!("{key}[{i}]"), item, rules)?;
                if rules {
                    check_heading(key, facts.rule, i, *x)?;
                }
            }
        }
        LeafMut::U32(n) => {
            *n = u32::try_from(integer(facts, key, value, rules)?).map_err(|_| bad(facts, key, value))?
        }
        LeafMut::U64(n) => *n = integer(facts, key, value, rules)?,
        LeafMut::Choice(slot) => match (facts.kind, value) {
            (Kind::Choice(names), Value::Str(name)) if names.contains(&name.as_str()) => {
                slot.set_index(names.iter().position(|n| n == name).unwrap_or_default());
            }
            _ => return Err(bad(facts, key, value)),
        },
        LeafMut::Bool(b) => match value {
            Value::Bool(v) => *b = *v,
            _ => return Err(bad(facts, key, value)),
        },
        LeafMut::Text(text) => {
            let Value::Str(s) = value else { return Err(bad(facts, key, value)) };
            check_text_length(key, s)?;
            if rules {
                check_leaf(key, facts, LeafRef::Text(s))?;
            }
            s.clone_into(text);
        }
        LeafMut::Points(points) => *points = read_points(facts, key, value, rules)?,
    }
    Ok(())
}

fn check_text_length(key: &str, s: &str) -> Result<(), Refusal> {
    if s.len() > MAX_TEXT {
        return Err(Refusal::new(key, format!("must be at most {MAX_TEXT} bytes long (got {})", s.len())));
    }
    Ok(())
}

/// The bounds on a points key's length (any for a rule that is not [`Rule::Points`]).
fn points_bounds(rule: Rule) -> (usize, usize) {
    match rule {
        Rule::Points { min, max } => (min, max),
        _ => (0, usize::MAX),
    }
}

fn check_points_count(key: &str, rule: Rule, n: usize) -> Result<(), Refusal> {
    let (min, max) = points_bounds(rule);
    if !(min..=max).contains(&n) {
        return Err(Refusal::new(key, format!("must have {min} to {max} points (got {n})")));
    }
    Ok(())
}

/// A list of points `[x, y]`: its length within the rule's bounds (checked before anything
/// is allocated for it), each point two numbers, finite where `rules`.
fn read_points(facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<Vec<[f64; 2]>, Refusal> {
    let Value::List(items) = value else {
        return Err(Refusal::new(key, format!("must be a list of points [x, y] (got {})", show(value))));
    };
    check_points_count(key, facts.rule, items.len())?;
    let mut points = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let at = format!("{key}[{i}]");
        let pair = match item {
            Value::List(xy) if xy.len() == 2 => xy,
            other => return Err(Refusal::new(at, format!("must be a point [x, y] (got {})", show(other)))),
        };
        let mut point = [0.0; 2];
        for (j, (x, v)) in point.iter_mut().zip(pair).enumerate() {
            *x = float(facts, &format!("{at}[{j}]"), v, false)?;
            if rules {
                check_float(&format!("{at}[{j}]"), Rule::Finite, *x)?;
            }
        }
        points.push(point);
    }
    Ok(points)
}

fn bad(facts: &Facts, key: &str, value: &Value) -> Refusal {
    Refusal::must_be(key, facts, &show(value))
}

/// A number for a float key: an int or a float (not a bool), checked by the rule if `rules`.
fn float(facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<f64, Refusal> {
    let x = match value {
        Value::Int(i) => *i as f64,
        Value::BigInt { float: Some(x), .. } | Value::Float(x) => *x,
        other => return Err(Refusal::new(key, format!("must be a finite number (got {})", show(other)))),
    };
    if rules {
        check_float(key, facts.rule, x)?;
    }
    Ok(x)
}

/// An integer in its type's range (floats and bools refused), and in the rule's if `rules`.
fn integer(facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<u64, Refusal> {
    let Value::Int(i) = value else { return Err(bad(facts, key, value)) };
    let n = u64::try_from(*i).map_err(|_| bad(facts, key, value))?;
    let type_max = match facts.kind {
        Kind::Int { max } => max,
        _ => u64::MAX,
    };
    if n > type_max {
        return Err(bad(facts, key, value));
    }
    if rules {
        check_int(key, facts, n)?;
    }
    Ok(n)
}

fn check_float(key: &str, rule: Rule, x: f64) -> Result<(), Refusal> {
    if !x.is_finite() {
        return Err(Refusal::new(key, format!("must be a finite number (got {})", fmt_float(x))));
    }
    if !rule.holds(x) {
        return Err(Refusal::new(key, format!("must be {} (got {})", rule.text(Kind::Float), fmt_float(x))));
    }
    Ok(())
}

/// A pose's heading (component 2 of a [`Rule::Pose`] vector) within [`MAX_HEADING`].
fn check_heading(key: &str, rule: Rule, component: usize, x: f64) -> Result<(), Refusal> {
    if rule == Rule::Pose && component == 2 && x.abs() > MAX_HEADING {
        return Err(Refusal::new(
            format!("{key}[2]"),
            format!(
                "must be a heading with |theta| <= {} rad (headings are not wrapped) (got {})",
                python_g(MAX_HEADING),
                fmt_float(x)
            ),
        ));
    }
    Ok(())
}

fn check_int(key: &str, facts: &Facts, n: u64) -> Result<(), Refusal> {
    match facts.rule {
        Rule::Integer { min, max } if !(min..=max).contains(&n) => Err(Refusal::must_be(key, facts, &n.to_string())),
        _ => Ok(()),
    }
}

/// Checks one value against its key's rule (each component of a vector); `key` names it.
///
/// # Errors
/// The [`Refusal`] naming `key` (`key[i]` for a component).
pub fn check_leaf(key: &str, facts: &Facts, value: LeafRef<'_>) -> Result<(), Refusal> {
    match value {
        LeafRef::Float(x) => check_float(key, facts.rule, x),
        LeafRef::Vector(xs) => xs.iter().enumerate().try_for_each(|(j, &x)| {
            check_float(&format!("{key}[{j}]"), facts.rule, x)?;
            check_heading(key, facts.rule, j, x)
        }),
        LeafRef::Int(n) => check_int(key, facts, n),
        LeafRef::Choice(_) | LeafRef::Bool(_) => Ok(()),
        LeafRef::Text(s) => {
            check_text_length(key, s)?;
            match facts.rule {
                Rule::Text(rule) if !(rule.holds)(s) => Err(Refusal::must_be(key, facts, &show(&Value::Str(s.into())))),
                _ => Ok(()),
            }
        }
        LeafRef::Points(points) => {
            check_points_count(key, facts.rule, points.len())?;
            for (i, p) in points.iter().enumerate() {
                for (j, &x) in p.iter().enumerate() {
                    check_float(&format!("{key}[{i}][{j}]"), Rule::Finite, x)?;
                }
            }
            Ok(())
        }
    }
}
