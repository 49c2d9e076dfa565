//! The scenario for Python: [`PyScenario`], the core's validated scenario as the one object
//! `lfsmc.Scenario` holds. Python objects become the core's [`Value`] tree (no JSON on the
//! way) and go through the core's one walker; the core's one writer gives them back. The
//! table of keys, the rules across keys and the limits are exported, so `lfsmc` states none
//! of them.

use std::hash::{Hash, Hasher};

use lfsmc_core::Scenario;
use lfsmc_core::scenario::keys;
use lfsmc_core::scenario::schema::{self as core, AnySection, Kind, LeafRef, Refusal, Value};
use lfsmc_core::scenario::{self as sc, parse};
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
        (LeafRef::Text(s), _) => s.into_bound_py_any(py),
        (LeafRef::Points(points), _) => {
            PyTuple::new(py, points.iter().map(|p| PyTuple::new(py, p)).collect::<PyResult<Vec<_>>>()?)?
                .into_bound_py_any(py)
        }
    }
}

/// One section of `s` as `{name: value}`.
fn section_dict<'py>(
    py: Python<'py>,
    s: &Scenario,
    section: &dyn AnySection<Scenario>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (i, facts) in section.facts().iter().enumerate() {
        if let Some(value) = section.leaf(s, i) {
            d.set_item(facts.name, leaf(py, value, facts.kind)?)?;
        }
    }
    Ok(d)
}

/// Checks one section's table (its keys, their rules and the section's rules across keys)
/// and returns it whole and normalised; messages name the keys under ``path`` (by default
/// ``section``).
///
/// Raises ScenarioError naming the first key that breaks a rule.
#[pyfunction]
#[pyo3(signature = (section, table, path = None))]
pub fn check_section<'py>(
    py: Python<'py>,
    section: &str,
    table: &Bound<'py, PyAny>,
    path: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = parse::parse_section(section, &to_value(table, 0), path.unwrap_or(section)).map_err(refusal)?;
    let at = sc::SECTIONS.iter().find(|sec| sec.path() == section);
    match at {
        Some(sec) => section_dict(py, &s, *sec),
        None => Err(ScenarioError::new_err(format!("{}: names no section", core::json_string(section)))),
    }
}

/// N = round(t_final / ts) + 1 (halves away from zero), as the core counts a run's samples.
#[pyfunction]
pub fn n_samples(ts: f64, t_final: f64) -> u64 {
    sc::n_samples(ts, t_final)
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
    for k in keys::keys() {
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
            core::Rule::Points { min, max } => (Some(min as u64), Some(max as u64)),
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
    let sections: Vec<(&str, &str)> = sc::SECTIONS.iter().map(|s| (s.path(), s.doc())).collect();
    m.add("SECTIONS", sections)?;
    let rules = PyList::empty(py);
    for rule in sc::RULES {
        let d = PyDict::new(py);
        d.set_item("scope", rule.scope)?;
        d.set_item("keys", PyTuple::new(py, rule.keys)?)?;
        d.set_item("doc", rule.doc)?;
        rules.append(d)?;
    }
    m.add("RULES", rules)?;
    m.add("MAX_RECORD_SAMPLES", sc::MAX_RECORD_SAMPLES)?;
    m.add("MAX_RUN_SAMPLES", sc::MAX_RUN_SAMPLES)?;
    m.add("MAX_DELAY_ENTRIES", sc::MAX_DELAY_ENTRIES)?;
    m.add("MAX_SUBSTEPS", sc::MAX_SUBSTEPS)?;
    m.add("MAX_ROBOTS", sc::MAX_ROBOTS)?;
    m.add("COINCIDENT_DISTANCE", lfsmc_core::model::relative_state::COINCIDENT_DISTANCE)?;
    m.add("MAX_HEADING", sc::MAX_HEADING)?;
    Ok(())
}

// ----------------------------------------------------------------- the scenario

/// A value of the core's tree as a Python object: tables as dicts, lists as lists (or, with
/// `tuples`, as tuples: how a vector reads as a value), numbers, strings, bools, None.
fn to_py<'py>(py: Python<'py>, value: &Value, tuples: bool) -> PyResult<Bound<'py, PyAny>> {
    match value {
        Value::Null => Ok(py.None().into_bound(py)),
        Value::Bool(b) => b.into_bound_py_any(py),
        Value::Int(i) => i.into_bound_py_any(py),
        Value::Float(x) => x.into_bound_py_any(py),
        Value::Str(s) | Value::BigInt { text: s, .. } | Value::Other(s) => s.into_bound_py_any(py),
        Value::List(items) => {
            let items = items.iter().map(|v| to_py(py, v, tuples)).collect::<PyResult<Vec<_>>>()?;
            if tuples {
                PyTuple::new(py, items)?.into_bound_py_any(py)
            } else {
                PyList::new(py, items)?.into_bound_py_any(py)
            }
        }
        Value::Table(entries) => {
            let d = PyDict::new(py);
            for (k, v) in entries {
                d.set_item(to_py(py, k, tuples)?, to_py(py, v, tuples)?)?;
            }
            d.into_bound_py_any(py)
        }
    }
}

/// Hashes a value as Python's `==` compares it: -0.0 as 0.0.
fn hash_value(value: &Value, h: &mut impl Hasher) {
    std::mem::discriminant(value).hash(h);
    match value {
        Value::Null => {}
        Value::Bool(b) => b.hash(h),
        Value::Int(i) => i.hash(h),
        Value::Float(x) => (if *x == 0.0 { 0.0 } else { *x }).to_bits().hash(h),
        Value::Str(s) | Value::BigInt { text: s, .. } | Value::Other(s) => s.hash(h),
        Value::List(items) => items.iter().for_each(|v| hash_value(v, h)),
        Value::Table(entries) => entries.iter().for_each(|(k, v)| {
            hash_value(k, h);
            hash_value(v, h);
        }),
    }
}

/// A scenario checked by every rule of the core, the start included, and immutable: what
/// ``lfsmc.Scenario`` holds, and what every run, sweep and controller of the bindings takes.
/// The bindings never check it themselves; the core's entry points check what they are given
/// once each (`Simulation::new` a run's scenario, `robot_setup` a controller's), as they do
/// for any Rust caller.
#[pyclass(name = "Scenario", module = "lfsmc._lfsmc", frozen)]
pub struct PyScenario {
    pub inner: Scenario,
}

impl PyScenario {
    fn of(inner: Scenario) -> Self {
        PyScenario { inner }
    }
}

#[pymethods]
impl PyScenario {
    /// The scenario of a table shaped like the TOML file (any mapping; missing keys take
    /// their defaults), checked by every rule.
    ///
    /// Raises ScenarioError with the core's one line naming the first key that breaks a rule.
    #[staticmethod]
    fn from_table(table: &Bound<'_, PyAny>) -> PyResult<Self> {
        Scenario::from_value(&to_value(table, 0)).map(Self::of).map_err(refusal)
    }

    /// The scenario as the file's nested tables: every section and key (vectors as lists),
    /// ``robots`` and the robots' ``disturbance.NAME`` tables where the scenario has them.
    fn to_table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.to_value(), false)
    }

    /// The value at a dotted key (a robot's: the value its run uses); vectors as tuples.
    ///
    /// Raises ScenarioError where the key names nothing.
    fn get<'py>(&self, py: Python<'py>, key: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let value = self.inner.get(&key_text(key)?).map_err(refusal)?;
        to_py(py, &value, true)
    }

    /// A new scenario with the dotted key set to ``value``, checked by every rule.
    ///
    /// Raises ScenarioError where the key names nothing or the new scenario breaks a rule.
    fn with_value(&self, key: &Bound<'_, PyAny>, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.inner.with_value(&key_text(key)?, to_value(value, 0)).map(Self::of).map_err(refusal)
    }

    /// N = round(t_final / ts) + 1, the run's samples.
    fn n_samples(&self) -> u64 {
        self.inner.n_samples()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyScenario>().is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __hash__(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        hash_value(&self.inner.to_value(), &mut h);
        h.finish()
    }

    /// Pickles as its table (read back, and checked, by ``from_table``).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let py = slf.py();
        let from_table = slf.get_type().getattr("from_table")?;
        Ok((from_table, (slf.get().to_table(py)?,)))
    }
}

/// A dotted key given from Python: a str, else ``scenario key: must be a str (got ...)``.
fn key_text(key: &Bound<'_, PyAny>) -> PyResult<String> {
    match key.cast::<PyString>() {
        Ok(s) => Ok(s.to_string_lossy().into_owned()),
        Err(_) => {
            Err(ScenarioError::new_err(format!("scenario key: must be a str (got {})", core::show(&to_value(key, 0)))))
        }
    }
}
