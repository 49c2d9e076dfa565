//! The core's scenario schema for Python: Python objects become the core's [`Value`] tree
//! (no JSON on the way) and go through the core's one walker; the table of keys, the rules
//! across keys and the constants are exported, so `lfsmc.scenario` states none of them.

use lfsmc_core::Scenario;
use lfsmc_core::schema::{self as core, AnySection, Kind, LeafRef, Level, Refusal, Value};
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};

use crate::errors::ScenarioError;

/// Deeper than this, a value is shown as `...` (a scenario is four levels deep).
const MAX_DEPTH: usize = 16;

/// The core's refusal as the ScenarioError Python raises: the same one line.
pub fn refusal(r: Refusal) -> PyErr {
    ScenarioError::new_err(r.to_string())
}

fn repr_text(obj: &Bound<'_, PyAny>) -> String {
    obj.repr().map(|r| r.to_string_lossy().into_owned()).unwrap_or_else(|_| "<unprintable>".into())
}

fn entries<'py>(pairs: impl Iterator<Item = (Bound<'py, PyAny>, Bound<'py, PyAny>)>, depth: usize) -> Value {
    Value::Table(pairs.map(|(k, v)| (to_value(&k, depth + 1), to_value(&v, depth + 1))).collect())
}

/// Any Python object as a [`Value`]: bool, int (beyond 128 bits with its text and nearest
/// float), float (subclasses such as numpy's float64 too), str, mappings, lists and tuples;
/// numpy arrays and scalars through their `tolist()`; anything else as its `repr`.
pub fn to_value(obj: &Bound<'_, PyAny>, depth: usize) -> Value {
    if depth > MAX_DEPTH {
        return Value::Other("...".into());
    }
    if obj.is_none() {
        return Value::Null;
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Value::Bool(b.is_true());
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i128>() {
            Ok(i) => Value::Int(i),
            Err(_) => Value::BigInt {
                // past Python's digit limit for str(int), say what it is
                text: obj
                    .str()
                    .map_or_else(|_| "<an integer too long to print>".into(), |s| s.to_string_lossy().into()),
                float: obj.extract::<f64>().ok(),
            },
        };
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Value::Float(f.value());
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Value::Str(s.to_string_lossy().into_owned());
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return entries(d.iter(), depth);
    }
    if let Ok(list) = obj.cast::<PyList>() {
        return Value::List(list.iter().map(|item| to_value(&item, depth + 1)).collect());
    }
    if let Ok(tuple) = obj.cast::<PyTuple>() {
        return Value::List(tuple.iter().map(|item| to_value(&item, depth + 1)).collect());
    }
    if let Ok(m) = obj.cast::<PyMapping>()
        && let Ok(items) = m.items()
    {
        let pairs: Vec<_> =
            items.iter().filter_map(|item| item.extract::<(Bound<PyAny>, Bound<PyAny>)>().ok()).collect();
        return entries(pairs.into_iter(), depth);
    }
    if !obj.is_instance_of::<PyBytes>()
        && obj.hasattr("tolist").unwrap_or(false)
        && let Ok(plain) = obj.call_method0("tolist")
    {
        return to_value(&plain, depth + 1);
    }
    // other numbers of Python's number tower (fractions.Fraction, say), as int() or float()
    if let Some(number) = abstract_number(obj) {
        return number;
    }
    Value::Other(repr_text(obj))
}

/// An instance of `numbers.Integral` as its `int()`, of `numbers.Real` as its `float()` (a
/// `float()` that overflows as the infinity of its sign is refused by the rule, as before).
fn abstract_number(obj: &Bound<'_, PyAny>) -> Option<Value> {
    let numbers = obj.py().import("numbers").ok()?;
    let is = |name: &str| numbers.getattr(name).and_then(|class| obj.is_instance(&class)).unwrap_or(false);
    if is("Integral") {
        let int = obj.call_method0("__index__").ok()?;
        return Some(to_value(&int, 0));
    }
    if is("Real") {
        return obj.call_method0("__float__").ok()?.extract::<f64>().ok().map(Value::Float);
    }
    None
}

fn leaf<'py>(py: Python<'py>, leaf: LeafRef<'_>, kind: Kind) -> PyResult<Bound<'py, PyAny>> {
    match (leaf, kind) {
        (LeafRef::Float(x), _) => x.into_bound_py_any(py),
        (LeafRef::Vector(xs), _) => PyTuple::new(py, xs)?.into_bound_py_any(py),
        (LeafRef::Int(n), _) => n.into_bound_py_any(py),
        (LeafRef::Choice(i), Kind::Choice(names)) => names.get(i).copied().unwrap_or_default().into_bound_py_any(py),
        (LeafRef::Choice(_), _) => "".into_bound_py_any(py),
        (LeafRef::Bool(b), _) => b.into_bound_py_any(py),
    }
}

/// One section of `s` as `{name: value}`.
fn section_dict<'py>(py: Python<'py>, s: &Scenario, section: &dyn AnySection) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (i, facts) in section.facts().iter().enumerate() {
        if let Some(value) = section.leaf(s, i) {
            d.set_item(facts.name, leaf(py, value, facts.kind)?)?;
        }
    }
    Ok(d)
}

/// The given keys of a robot's table or of a robot's disturbance, `{name: value}`.
fn given_dict<'py, 'a>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    given: impl Iterator<Item = (&'static core::Facts, LeafRef<'a>)>,
) -> PyResult<()> {
    for (facts, value) in given {
        d.set_item(facts.name, leaf(py, value, facts.kind)?)?;
    }
    Ok(())
}

/// `[[robots]]` as a list of tables holding the keys each robot gives.
fn robots_list<'py>(py: Python<'py>, s: &Scenario) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for r in &s.robots {
        let d = PyDict::new(py);
        d.set_item("name", &r.name)?;
        if let Some(leader) = &r.leader {
            d.set_item("leader", leader)?;
        }
        d.set_item("pose", PyTuple::new(py, r.pose)?)?;
        if let Some(x) = r.d_star {
            d.set_item("d_star", x)?;
        }
        if let Some(x) = r.alpha_star {
            d.set_item("alpha_star", x)?;
        }
        given_dict(py, &d, r.controller.given().into_iter())?;
        list.append(d)?;
    }
    Ok(list)
}

/// The whole scenario as the file's nested tables (vectors as tuples); `robots` and the
/// robots' `disturbance.NAME` tables only where the scenario has them.
fn scenario_dict<'py>(py: Python<'py>, s: &Scenario) -> PyResult<Bound<'py, PyDict>> {
    let root = sections_dict(py, s)?;
    if !s.robots.is_empty() {
        root.set_item("robots", robots_list(py, s)?)?;
        if let Some(disturbance) = root.get_item("disturbance")? {
            let disturbance = disturbance.cast_into::<PyDict>()?;
            for (name, o) in &s.disturbance.robots {
                let d = PyDict::new(py);
                given_dict(py, &d, o.given())?;
                disturbance.set_item(name, d)?;
            }
        }
    }
    Ok(root)
}

/// Every section of the schema as nested tables.
fn sections_dict<'py>(py: Python<'py>, s: &Scenario) -> PyResult<Bound<'py, PyDict>> {
    let root = PyDict::new(py);
    for section in lfsmc_core::scenario::SECTIONS {
        let mut table = root.clone();
        let mut parts = section.path().split('.').peekable();
        while let Some(part) = parts.next() {
            if parts.peek().is_none() {
                table.set_item(part, section_dict(py, s, *section)?)?;
            } else {
                let inner = match table.get_item(part)? {
                    Some(existing) => existing.cast_into::<PyDict>()?,
                    None => {
                        let inner = PyDict::new(py);
                        table.set_item(part, &inner)?;
                        inner
                    }
                };
                table = inner;
            }
        }
    }
    Ok(root)
}

/// Checks a scenario table shaped like the TOML file (any mapping; missing keys take their
/// defaults) against every rule of the core, and returns it whole and normalised: every
/// section and key, ints given for floats as floats, vectors as tuples of float.
///
/// Raises ScenarioError with the core's one line naming the first key that breaks a rule.
#[pyfunction]
pub fn check_scenario<'py>(py: Python<'py>, table: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let s = core::parse(&to_value(table, 0), Level::Start).map_err(refusal)?;
    scenario_dict(py, &s)
}

/// Checks one section's table (its keys, their rules and the section's rules across keys)
/// and returns it whole and normalised; messages name the keys under ``path`` (by default
/// ``section``).
///
/// Raises ScenarioError as :func:`check_scenario` does.
#[pyfunction]
#[pyo3(signature = (section, table, path = None))]
pub fn check_section<'py>(
    py: Python<'py>,
    section: &str,
    table: &Bound<'py, PyAny>,
    path: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = core::parse_section(section, &to_value(table, 0), path.unwrap_or(section)).map_err(refusal)?;
    let at = lfsmc_core::scenario::SECTIONS.iter().find(|sec| sec.path() == section);
    match at {
        Some(sec) => section_dict(py, &s, *sec),
        None => Err(ScenarioError::new_err(format!("{}: names no section", core::json_string(section)))),
    }
}

/// Resolves a dotted key: ``"follower.lambda[0]"`` gives ``("follower.lambda", 0)``,
/// ``"leader.pose"`` gives ``("leader.pose", None)``.
///
/// Raises ScenarioError (``"KEY": names no scenario field``, ...).
#[pyfunction]
pub fn lookup_key(key: &str) -> PyResult<(String, Option<usize>)> {
    core::lookup(key)
        .map(|(k, index)| (k.path(), index))
        .map_err(|rule| ScenarioError::new_err(format!("{}: {rule}", core::show(&Value::Str(key.into())))))
}

/// N = round(t_final / ts) + 1 (halves away from zero), as the core counts a run's samples.
#[pyfunction]
pub fn n_samples(ts: f64, t_final: f64) -> u64 {
    core::n_samples(ts, t_final)
}

/// A value as the core's messages show it (numbers as ``repr``, strings in double quotes,
/// one line of at most 80 characters).
#[pyfunction]
pub fn show(value: &Bound<'_, PyAny>) -> String {
    core::show(&to_value(value, 0))
}

/// The schema's table, one dict a key in file order.
fn schema_table(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let defaults = Scenario::default();
    let list = PyList::empty(py);
    for k in core::keys() {
        let facts = k.facts;
        let d = PyDict::new(py);
        d.set_item("key", k.path())?;
        d.set_item("section", k.section.path())?;
        d.set_item("name", facts.name)?;
        d.set_item("kind", facts.kind.name())?;
        d.set_item("length", if let Kind::Vector(n) = facts.kind { Some(n) } else { None })?;
        let default = k.get(&defaults).map(|v| leaf(py, v, facts.kind)).transpose()?;
        d.set_item("default", default)?;
        d.set_item("unit", facts.unit)?;
        d.set_item("rule", facts.rule.doc(facts.kind))?;
        d.set_item("must_be", facts.rule.text(facts.kind))?;
        d.set_item("doc", facts.doc)?;
        let choices = if let Kind::Choice(names) = facts.kind { Some(PyTuple::new(py, names)?) } else { None };
        d.set_item("choices", choices)?;
        let (min, max) = match facts.rule {
            core::Rule::Integer { min, max } => (Some(min), Some(max)),
            _ => (None, None),
        };
        d.set_item("min", min)?;
        d.set_item("max", max)?;
        list.append(d)?;
    }
    Ok(list)
}

/// Adds the schema's tables and the scenario's constants to the module.
pub fn add_exports(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SCHEMA", schema_table(py)?)?;
    let sections: Vec<(&str, &str)> = lfsmc_core::scenario::SECTIONS.iter().map(|s| (s.path(), s.doc())).collect();
    m.add("SECTIONS", sections)?;
    let rules = PyList::empty(py);
    for rule in lfsmc_core::scenario::RULES {
        let d = PyDict::new(py);
        d.set_item("scope", rule.scope)?;
        d.set_item("keys", PyTuple::new(py, rule.keys)?)?;
        d.set_item("doc", rule.doc)?;
        rules.append(d)?;
    }
    m.add("RULES", rules)?;
    m.add("MAX_RECORD_SAMPLES", lfsmc_core::scenario::MAX_RECORD_SAMPLES)?;
    m.add("MAX_RUN_SAMPLES", lfsmc_core::scenario::MAX_RUN_SAMPLES)?;
    m.add("MAX_SUBSTEPS", lfsmc_core::scenario::MAX_SUBSTEPS)?;
    m.add("COINCIDENT_DISTANCE", core::COINCIDENT_DISTANCE)?;
    m.add("MAX_HEADING", core::MAX_HEADING)?;
    Ok(())
}
