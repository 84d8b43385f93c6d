//! Python ⇄ Rust: overrides, JSON values, vectors and trajectories.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};
use pyo3::IntoPyObjectExt;

use tddob_lab::signals::csv_signals;
use tddob_lab::{Row, RowSink};

/// Deepest nesting of lists and tables a value given to tddob may have: far past any scene
/// value, and far short of what would overflow the stack converting it.
pub const MAX_NESTING: usize = 64;

fn too_deep() -> PyErr {
    PyValueError::new_err(format!(
        "a value nested deeper than {MAX_NESTING} lists or tables is no scene value"
    ))
}

/// A Python value as the TOML text of a `--set key=value` right-hand side.
fn toml_text(value: &Bound<'_, PyAny>, nested: bool) -> PyResult<String> {
    toml_at(value, nested, 0)
}

/// [`toml_text`] at nesting `depth`.
fn toml_at(value: &Bound<'_, PyAny>, nested: bool, depth: usize) -> PyResult<String> {
    if depth > MAX_NESTING {
        return Err(too_deep());
    }
    if let Ok(s) = value.cast::<PyString>() {
        let s = s.to_cow()?.into_owned();
        // A bare string at the top is what the CLI gets (`controller.variant=pd`); inside an
        // array or table it must be quoted.
        return Ok(if nested {
            serde_json::to_string(&s).expect("a string serialises")
        } else {
            s
        });
    }
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(if b.is_true() { "true" } else { "false" }.into());
    }
    if value.is_instance_of::<PyInt>() {
        return Ok(value.str()?.to_cow()?.into_owned());
    }
    if value.is_instance_of::<PyFloat>() {
        // A plain float's repr is the shortest round-trip text (`0.1`, `1e-05`, `inf`), valid
        // TOML; a subclass such as numpy's float64 has its own repr (`np.float64(0.1)`).
        let v: f64 = value.extract()?;
        return Ok(if v.is_nan() {
            "nan".into()
        } else {
            PyFloat::new(value.py(), v).repr()?.to_cow()?.into_owned()
        });
    }
    // numpy arrays and scalars as the Python values they hold.
    if value.hasattr("tolist")? && !value.is_instance_of::<PyList>() {
        return toml_at(&value.call_method0("tolist")?, nested, depth);
    }
    if let Ok(m) = value.cast::<PyMapping>() {
        let mut parts = Vec::new();
        for item in m.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let k = key(&k, "a table", "field names")?;
            parts.push(format!(
                "{} = {}",
                serde_json::to_string(&k).expect("a string serialises"),
                toml_at(&v, true, depth + 1)?
            ));
        }
        return Ok(format!("{{ {} }}", parts.join(", ")));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let parts: PyResult<Vec<String>> = value
            .try_iter()?
            .map(|v| toml_at(&v?, true, depth + 1))
            .collect();
        return Ok(format!("[{}]", parts?.join(", ")));
    }
    // numpy scalars and anything else with a float value.
    if let Ok(v) = value.extract::<f64>() {
        return Ok(PyFloat::new(value.py(), v).repr()?.to_cow()?.into_owned());
    }
    Err(PyTypeError::new_err(format!(
        "cannot write {} as a scene value",
        value.repr()?
    )))
}

/// `e`, a `ValueError` or `TypeError` about a value, as one about the argument `name`.
pub fn named(py: Python<'_>, e: PyErr, name: &str) -> PyErr {
    let message = format!("{name}: {}", e.value(py));
    if e.is_instance_of::<PyTypeError>(py) {
        PyTypeError::new_err(message)
    } else if e.is_instance_of::<PyValueError>(py) {
        PyValueError::new_err(message)
    } else {
        e
    }
}

/// The name of `value`'s type, for messages.
pub fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// A bool argument `name`: `True`/`False` (or a numpy bool); anything else is a `TypeError`
/// naming the argument (a str such as "no" would read as true).
pub fn flag(value: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(b.is_true());
    }
    let numpy_bool = value.py().import("numpy")?.getattr("bool_")?;
    if value.is_instance(&numpy_bool)? {
        return value.is_truthy();
    }
    Err(PyTypeError::new_err(format!(
        "{name}: expected a bool, got {}",
        type_name(value)
    )))
}

/// A bool for each of `n` joints: one bool (for every joint) or a sequence of `n`.
pub fn flags(value: &Bound<'_, PyAny>, n: usize, name: &str) -> PyResult<Vec<bool>> {
    if let Ok(b) = flag(value, name) {
        return Ok(vec![b; n]);
    }
    let bad = || {
        PyTypeError::new_err(format!(
            "{name}: expected a bool or a sequence of {n} bools, got {}",
            type_name(value)
        ))
    };
    if value.is_instance_of::<PyString>() || value.is_instance_of::<PyBytes>() {
        return Err(bad());
    }
    let items = value.try_iter().map_err(|_| bad())?;
    let mut out = Vec::new();
    for (i, item) in items.enumerate() {
        out.push(flag(&item?, &format!("{name}[{i}]"))?);
        if out.len() > n {
            break;
        }
    }
    if out.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {n} values, got {}",
            value
                .len()
                .map_or_else(|_| out.len().to_string(), |l| l.to_string())
        )));
    }
    Ok(out)
}

/// A path argument `name`: a `str` or an `os.PathLike` of one (`pathlib.Path`). Anything
/// else, bytes included, is a `TypeError` naming the argument.
pub fn path(value: &Bound<'_, PyAny>, name: &str) -> PyResult<PathBuf> {
    let py = value.py();
    let bad = |what: String| {
        PyTypeError::new_err(format!(
            "{name}: expected a path (a str or an os.PathLike such as pathlib.Path), got {what}"
        ))
    };
    let text = py
        .import("os")?
        .getattr("fspath")?
        .call1((value,))
        .map_err(|_| bad(type_name(value)))?;
    if !text.is_instance_of::<PyString>() {
        return Err(bad(format!(
            "{} (decode it first: os.fsdecode(path))",
            type_name(&text)
        )));
    }
    // Through OsString: a file name that is no UTF-8 (surrogate-escaped) stays as it is.
    text.extract::<PathBuf>().map_err(|_| bad(type_name(value)))
}

/// An optional path argument: None is none.
pub fn optional_path(value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<PathBuf>> {
    value
        .filter(|v| !v.is_none())
        .map(|v| path(v, name))
        .transpose()
}

/// Paths: one path, or a list of them (`package_paths`).
pub fn paths(value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Vec<PathBuf>> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok(Vec::new());
    };
    if value.is_instance_of::<PyString>() || value.hasattr("__fspath__")? {
        return Ok(vec![path(value, name)?]);
    }
    if value.is_instance_of::<PyBytes>() || !value.hasattr("__iter__")? {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a list of paths, got {}",
            type_name(value)
        )));
    }
    value
        .try_iter()?
        .enumerate()
        .map(|(i, item)| path(&item?, &format!("{name}[{i}]")))
        .collect()
}

/// Strings: one string (split at commas), or a list of them (`controllers`).
pub fn strings(value: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<String>> {
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(s
            .to_cow()?
            .split(',')
            .map(|c| c.trim().to_string())
            .filter(|c| !c.is_empty())
            .collect());
    }
    if value.is_instance_of::<PyBytes>() || !value.hasattr("__iter__")? {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a list of str, got {}",
            type_name(value)
        )));
    }
    str_items(value, name, "a str")
}

/// The items of the iterable `value`, each a `str`, else a `TypeError` naming `name[i]` and
/// what was `expected`.
fn str_items(value: &Bound<'_, PyAny>, name: &str, expected: &str) -> PyResult<Vec<String>> {
    value
        .try_iter()?
        .enumerate()
        .map(|(i, item)| {
            let item = item?;
            item.cast::<PyString>()
                .map_err(|_| {
                    PyTypeError::new_err(format!(
                        "{name}[{i}]: expected {expected}, got {}",
                        type_name(&item)
                    ))
                })?
                .to_cow()
                .map(|c| c.into_owned())
        })
        .collect()
}

/// A key of a dict argument `name`: a `str`, else a `TypeError` naming the argument.
pub fn key(key: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<String> {
    match key.cast::<PyString>() {
        Ok(s) => Ok(s.to_cow()?.into_owned()),
        Err(_) => Err(PyTypeError::new_err(format!(
            "{name}: keys must be str ({what}), got {} {}",
            type_name(key),
            key.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))),
    }
}

/// `set=`: a mapping `{"controller.kp": 50}` or a sequence of `"key=value"` strings, as the
/// CLI's `--set` overrides. A nested mapping merges into the scene's table key by key:
/// `{"controller": {"kp": 50}}` is `controller.kp=50` (the rest of `[controller]` stays); a
/// table is replaced whole by its TOML text as a string (`{"controller.q_filter":
/// "{ type = \"identity\" }"}`).
pub fn overrides(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set.filter(|s| !s.is_none()) else {
        return Ok(Vec::new());
    };
    if let Ok(s) = set.cast::<PyString>() {
        return Ok(vec![s.to_cow()?.into_owned()]);
    }
    if let Ok(m) = set.cast::<PyMapping>() {
        let mut out = Vec::new();
        merged(m, "", &mut out, 0)?;
        return Ok(out);
    }
    if set.is_instance_of::<PyBytes>() || !set.hasattr("__iter__")? {
        return Err(PyTypeError::new_err(format!(
            "set: give a dict {{key: value}} or a list of \"key=value\" strings, got {}",
            type_name(set)
        )));
    }
    str_items(set, "set", "a \"key=value\" string")
}

/// The overrides of the mapping `m` under the dotted key `prefix`, nested mappings merged.
fn merged(
    m: &Bound<'_, PyMapping>,
    prefix: &str,
    out: &mut Vec<String>,
    depth: usize,
) -> PyResult<()> {
    if depth > MAX_NESTING {
        return Err(too_deep());
    }
    let name = if prefix.is_empty() {
        "set".to_string()
    } else {
        format!("set {prefix:?}")
    };
    for item in m.items()?.iter() {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
        let k = key(&k, &name, "override names such as \"controller.kp\"")?;
        let dotted = if prefix.is_empty() {
            k
        } else {
            format!("{prefix}.{k}")
        };
        if let Ok(inner) = v.cast::<PyMapping>() {
            if inner.len()? == 0 {
                return Err(PyValueError::new_err(format!(
                    "set {dotted:?}: an empty dict changes nothing (a dict merges into the scene's table; to replace the table, give its TOML text as a str)"
                )));
            }
            merged(inner, &dotted, out, depth + 1)?;
            continue;
        }
        let text =
            toml_text(&v, false).map_err(|e| named(m.py(), e, &format!("set {dotted:?}")))?;
        out.push(format!("{dotted}={text}"));
    }
    Ok(())
}

/// One grid axis's values (`grid={key: values}`) as the CLI's `--grid key=v1,v2` text values:
/// a list (or any iterable but a mapping) of values, or a str of comma-separated ones.
pub fn grid_values(key: &str, values: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(s) = values.cast::<PyString>() {
        return Ok(s
            .to_cow()?
            .split(',')
            .map(|v| v.trim().to_string())
            .filter(|v| !v.is_empty())
            .collect());
    }
    if values.is_instance_of::<PyBytes>()
        || values.cast::<PyMapping>().is_ok()
        || !values.hasattr("__iter__")?
    {
        return Err(PyTypeError::new_err(format!(
            "grid {key:?}: give a list of values, e.g. [50, 100], got {}",
            type_name(values)
        )));
    }
    values
        .try_iter()?
        .enumerate()
        .map(|(i, v)| {
            toml_text(&v?, false).map_err(|e| named(values.py(), e, &format!("grid {key:?}[{i}]")))
        })
        .collect()
}

/// A JSON value as plain Python objects (None, bool, int, float, str, list, dict).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_bound_py_any(py)?,
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_bound_py_any(py)?
            } else if let Some(u) = n.as_u64() {
                u.into_bound_py_any(py)?
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py)?
            }
        }
        Value::String(s) => s.into_bound_py_any(py)?,
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(k, json_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// Anything serde serialises, as the JSON the CLI prints, in Python objects.
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value)
        .map_err(|e| PyValueError::new_err(format!("cannot serialise: {e}")))?;
    json_to_py(py, &v)
}

/// An int argument `name` that counts something, in `min..=max`: a Python int or anything
/// with `__index__` (numpy's ints). Out of range (negative, say) it is `invalid("NAME: must be
/// >= MIN, got -1")` — PyO3's own conversion raises an `OverflowError` that names nothing —,
/// and anything else (a float, a bool, a string) is a `TypeError` naming the argument.
pub fn count(
    value: &Bound<'_, PyAny>,
    name: &str,
    (min, max): (usize, usize),
    invalid: fn(String) -> PyErr,
) -> PyResult<usize> {
    if value.is_instance_of::<PyBool>() || !value.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an int, got {}",
            value.get_type().name()?
        )));
    }
    let int = value.call_method0("__index__")?;
    let text = int.str()?;
    match int.extract::<usize>() {
        Ok(n) if (min..=max).contains(&n) => Ok(n),
        Ok(n) if n < min => Err(invalid(format!("{name}: must be >= {min}, got {text}"))),
        Err(_) if int.lt(0)? => Err(invalid(format!("{name}: must be >= {min}, got {text}"))),
        _ => Err(invalid(format!("{name}: must be <= {max}, got {text}"))),
    }
}

pub fn array<'py>(py: Python<'py>, values: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, values)
}

/// A vector of `n` finite numbers from a numpy array, a sequence or one number (for every
/// joint). `n == 0`: any length.
pub fn vector(value: &Bound<'_, PyAny>, n: usize, name: &str) -> PyResult<Vec<f64>> {
    let values = numbers(value, n, name)?;
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}[{i}]: must be finite, got {v}"
        )));
    }
    Ok(values)
}

/// As [`vector`], +∞ allowed (a limit that is none).
pub fn limits(value: &Bound<'_, PyAny>, n: usize, name: &str) -> PyResult<Vec<f64>> {
    let values = numbers(value, n, name)?;
    if let Some((i, v)) = values
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_nan() || **v == f64::NEG_INFINITY)
    {
        return Err(PyValueError::new_err(format!(
            "{name}[{i}]: must be a number or inf, got {v}"
        )));
    }
    Ok(values)
}

fn numbers(value: &Bound<'_, PyAny>, n: usize, name: &str) -> PyResult<Vec<f64>> {
    let values: Vec<f64> = if let Ok(a) = value.cast::<PyArray1<f64>>() {
        let r = a.readonly();
        match r.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => r.as_array().iter().copied().collect(),
        }
    } else if let Ok(x) = value.extract::<f64>() {
        vec![x; n.max(1)]
    } else if let Ok(a) = value.cast::<numpy::PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(PyValueError::new_err(format!(
                "{name}: expected a 1-D array, got {} dimensions",
                a.ndim()
            )));
        }
        // Real numbers only: a complex array would lose its imaginary part, an object array
        // of None would turn into NaN.
        let kind: String = value.getattr("dtype")?.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "f" | "i" | "u" | "b") {
            return Err(PyTypeError::new_err(format!(
                "{name}: expected an array of real numbers, got dtype {}",
                value.getattr("dtype")?.str()?
            )));
        }
        value
            .call_method1("astype", ("float64",))?
            .extract::<Vec<f64>>()?
    } else {
        value.extract::<Vec<f64>>().map_err(|_| {
            PyTypeError::new_err(format!(
                "{name}: expected numbers (an array, a list or a float)"
            ))
        })?
    };
    if n > 0 && values.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {n} values (one per joint), got {}",
            values.len()
        )));
    }
    Ok(values)
}

/// A trajectory in memory: the columns of `trajectory.csv`, in its order.
#[derive(Default)]
pub struct Trajectory {
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Trajectory {
    pub fn new(header: Vec<String>) -> Self {
        let columns = vec![Vec::new(); header.len()];
        Trajectory { header, columns }
    }

    /// `{"t": array, "q.<joint>": array, ...}` in the CSV's column order.
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.to_dict_with(py, &self.header)
    }

    /// [`Trajectory::to_dict`] with the column names `header` (rows recorded without one),
    /// every column present (empty if none was recorded).
    pub fn to_dict_with<'py>(
        &self,
        py: Python<'py>,
        header: &[String],
    ) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (i, name) in header.iter().enumerate() {
            let column = self.columns.get(i).map_or(&[][..], Vec::as_slice);
            dict.set_item(name, PyArray1::from_slice(py, column))?;
        }
        Ok(dict)
    }
}

impl<E> RowSink<E> for Trajectory {
    fn record(&mut self, row: &Row) -> Result<(), E> {
        let width = 1 + row.joints.len() * csv_signals().count();
        if self.columns.len() < width {
            self.columns.resize_with(width, Vec::new);
        }
        let mut columns = self.columns.iter_mut();
        if let Some(c) = columns.next() {
            c.push(row.time);
        }
        for joint in &row.joints {
            for signal in csv_signals() {
                if let Some(c) = columns.next() {
                    c.push((signal.value)(joint));
                }
            }
        }
        Ok(())
    }
}

/// Plain Python objects (dict, list, str, bool, int, float, None) as a JSON value, nested at
/// most [`MAX_NESTING`] deep.
pub fn py_to_json(value: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    json_at(value, 0)
}

/// [`py_to_json`] at nesting `depth`.
fn json_at(value: &Bound<'_, PyAny>, depth: usize) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if depth > MAX_NESTING {
        return Err(too_deep());
    }
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if value.is_instance_of::<PyInt>() {
        if let Ok(i) = value.extract::<i64>() {
            return Ok(Value::from(i));
        }
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(m) = value.cast::<PyMapping>() {
        let mut map = serde_json::Map::new();
        for item in m.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            map.insert(key(&k, "a dict", "field names")?, json_at(&v, depth + 1)?);
        }
        return Ok(Value::Object(map));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: PyResult<Vec<Value>> =
            value.try_iter()?.map(|v| json_at(&v?, depth + 1)).collect();
        return Ok(Value::Array(items?));
    }
    let v: f64 = value.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "cannot read {} as a parameter value",
            value.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    })?;
    Ok(serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number))
}

/// `--lock` entries from a dict `{joint: value}` or `"JOINT=VALUE"` strings.
pub(crate) fn locks(lock: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(lock) = lock.filter(|l| !l.is_none()) else {
        return Ok(Vec::new());
    };
    if let Ok(m) = lock.cast::<PyMapping>() {
        let mut out = Vec::new();
        for item in m.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let k = key(&k, "lock", "joint names")?;
            let v: f64 = if v.is_instance_of::<PyBool>() {
                None
            } else {
                v.extract().ok()
            }
            .ok_or_else(|| {
                PyTypeError::new_err(format!(
                    "lock {k:?}: expected a number (the position to hold, rad or m), got {}",
                    type_name(&v)
                ))
            })?;
            out.push(format!("{k}={v:?}"));
        }
        return Ok(out);
    }
    strings(lock, "lock")
}
