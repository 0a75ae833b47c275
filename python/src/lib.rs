//! `pamsnake._native`: the Python bindings of pamsnake. The Python package
//! `pamsnake` (python/pamsnake/__init__.py) wraps these functions with
//! argument handling and docstrings; everything here runs the library's
//! own code: the scenario parser and its checks, the backends of
//! `pamsnake::backends`, the trajectory rows of `simulate --trajectory` and
//! the `optimize`/`sweep` commands.
//!
//! Work runs on a Rust thread while the calling Python thread waits with
//! the GIL released, checking for signals every 50 ms, so other Python
//! threads run and Ctrl-C raises `KeyboardInterrupt` promptly. Panics are
//! caught and raised as `RuntimeError`.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString};

use pamsnake::backends::cpu::{isa, Isa};
use pamsnake::backends::{self, BackendError, BackendKind, Precision, Request};
use pamsnake::cli::{BadInput, Cli, Command};
use pamsnake::integration::Outcome;
use pamsnake::metrics::METRICS;
use pamsnake::report::trajectory;
use pamsnake::scenario::{self, KeySpec, Kind, Scenario, Setting, Source, Value, KEYS};

// ---------------------------------------------------------------- errors

/// `pamsnake.ConfigError` (defined in pamsnake/_errors.py, a `ValueError`)
/// for a library `ConfigError`: its message, origin and line.
fn config_error(py: Python<'_>, e: &scenario::ConfigError) -> PyErr {
    raise_config(py, &e.message, e.origin.as_deref(), e.line)
}

fn raise_config(py: Python<'_>, message: &str, origin: Option<&str>, line: Option<usize>) -> PyErr {
    let class = py
        .import("pamsnake._errors")
        .and_then(|m| m.getattr("ConfigError"));
    match class.and_then(|c| c.call1((message, origin, line))) {
        Ok(instance) => PyErr::from_value(instance),
        Err(e) => e,
    }
}

/// A `BackendError` as the command line classes it: bad input (exit code 2)
/// is a `ConfigError`, anything else (no adapter, a lost device) a `RuntimeError`.
fn backend_error(py: Python<'_>, e: &BackendError) -> PyErr {
    match e {
        BackendError::CpuIsF64
        | BackendError::TooManyLinks { .. }
        | BackendError::Rk4OnGpu
        | BackendError::F32Eps { .. }
        | BackendError::F32Links { .. } => raise_config(py, &e.to_string(), None, None),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// An error of a command: bad input as `ConfigError` (with the command
/// line's text), the rest as `RuntimeError`.
fn command_error(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    if let Some(c) = e.downcast_ref::<scenario::ConfigError>() {
        return config_error(py, c);
    }
    if let Some(b) = e.downcast_ref::<BadInput>() {
        return raise_config(py, &b.0, None, None);
    }
    if let Some(b) = e.downcast_ref::<BackendError>() {
        return backend_error(py, b);
    }
    PyRuntimeError::new_err(format!("{e:#}"))
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f`, turning a panic into a `RuntimeError`.
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(PyRuntimeError::new_err(format!(
            "pamsnake panicked (a bug; please report it): {}",
            panic_text(p.as_ref())
        ))),
    }
}

// ---------------------------------------------------------------- waiting

/// Waits for `rx` with the GIL released, checking signals every 50 ms. On
/// a signal's exception `on_signal` decides: true keeps waiting (the
/// exception is dropped; the caller has asked the work to stop), false
/// raises it now (the work goes on in the background and its result is
/// dropped).
fn wait_for<T: Send>(
    py: Python<'_>,
    rx: Receiver<T>,
    mut on_signal: impl FnMut() -> bool,
) -> PyResult<T> {
    let mut rx = rx;
    loop {
        let (back, got) = py.detach(move || {
            let got = rx.recv_timeout(Duration::from_millis(50));
            (rx, got)
        });
        rx = back;
        // Checked whether or not the result came: a batch of fast chunks
        // must still see Ctrl-C between them.
        if let Err(e) = py.check_signals() {
            if !on_signal() {
                return Err(e);
            }
        }
        match got {
            Ok(v) => return Ok(v),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                return Err(PyRuntimeError::new_err(
                    "pamsnake's worker thread ended without a result",
                ))
            }
        }
    }
}

/// Runs `f` on a new thread and waits for it (see [`wait_for`]); a panic
/// in `f` is a `RuntimeError`.
fn on_thread<T: Send + 'static>(
    py: Python<'_>,
    on_signal: impl FnMut() -> bool,
    f: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("pamsnake".into())
        .spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(f)).map_err(|p| panic_text(p.as_ref()));
            let _ = tx.send(r);
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread: {e}")))?;
    wait_for(py, rx, on_signal)?.map_err(|p| {
        PyRuntimeError::new_err(format!("pamsnake panicked (a bug; please report it): {p}"))
    })
}

// ---------------------------------------------------------------- keys and values

/// The key `name` names: `section.key`, or a key name unique across
/// sections (`h1_mm`); otherwise the message the parser gives, with the
/// nearest valid key.
fn resolve_key(name: &str) -> Result<&'static KeySpec, String> {
    if let Some((section, key)) = name.split_once('.') {
        return scenario::lookup(section.trim(), key.trim());
    }
    if let Some(k) = scenario::key_by_name(name) {
        return Ok(k);
    }
    let sections: Vec<&str> = KEYS
        .iter()
        .filter(|k| k.name == name)
        .map(|k| k.section)
        .collect();
    if sections.len() > 1 {
        return Err(format!(
            "`{name}` is a key of several sections ({}): write section.key",
            sections.join(", ")
        ));
    }
    let hint = scenario::nearest(name, KEYS.iter().map(|k| k.name))
        .and_then(|n| {
            scenario::key_by_name(n)
                .map(|k| k.path())
                .or(Some(n.to_string()))
        })
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default();
    Err(format!(
        "unknown key `{name}`{hint}; keys are section.key (robot.h1_mm) or a key name unique across sections (h1_mm, links, mu_b, …)"
    ))
}

/// A Python value as the TOML value a file would hold.
fn toml_value(v: &Bound<'_, PyAny>) -> Result<toml_edit::Value, String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml_edit::Value::from(
            v.extract::<bool>().map_err(|e| e.to_string())?,
        ));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml_edit::Value::from(
            v.extract::<f64>().map_err(|e| e.to_string())?,
        ));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml_edit::Value::from(s.to_string()));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml_edit::Value::from(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml_edit::Value::from(x));
    }
    let type_name = v
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into());
    Err(format!("a value of type {type_name}"))
}

fn value_to_py<'py>(py: Python<'py>, key: &KeySpec, value: Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Number(x) if key.kind == Kind::Count => (x as i64).into_pyobject(py)?.into_any(),
        Value::Number(x) => x.into_pyobject(py)?.into_any(),
        Value::Auto => "auto".into_pyobject(py)?.into_any(),
        Value::Name(n) => n.into_pyobject(py)?.into_any(),
        Value::Recorded(r) => r.file.display().to_string().into_pyobject(py)?.into_any(),
    })
}

// ---------------------------------------------------------------- Scenario

/// A complete design: the model of docs/model.md with its simulation settings.
///
/// ``Scenario(overrides=None, **kwargs)``: the defaults (the paper's two-link
/// module) with keys set as in scenario files, ``section.key`` or a key name
/// unique across sections: ``Scenario({"robot.h1_mm": 100.0})``,
/// ``Scenario(h1_mm=100.0, links=4)``. Values in the files' units; counts are
/// ints, names and ``"auto"`` strings. Bad keys or values raise
/// ``pamsnake.ConfigError`` with the message ``--set`` gives.
#[pyclass(name = "Scenario", module = "pamsnake._native", frozen)]
#[derive(Clone)]
struct PyScenario {
    settings: Vec<Setting>,
    scenario: Scenario,
    warnings: Vec<String>,
}

impl PyScenario {
    fn build(py: Python<'_>, settings: Vec<Setting>) -> PyResult<Self> {
        let loaded = Scenario::build(&settings).map_err(|e| config_error(py, &e))?;
        Ok(Self {
            settings,
            scenario: loaded.scenario,
            warnings: loaded.warnings,
        })
    }

    /// `settings` followed by the overrides of a mapping and keywords.
    fn with_overrides(
        py: Python<'_>,
        mut settings: Vec<Setting>,
        maps: [Option<&Bound<'_, PyDict>>; 2],
    ) -> PyResult<Self> {
        for map in maps.into_iter().flatten() {
            for (k, v) in map.iter() {
                let name: String = k.extract().map_err(|_| {
                    raise_config(py, &format!("keys are strings, not {k}"), None, None)
                })?;
                let repr = v.repr().map(|r| r.to_string()).unwrap_or_default();
                let origin = format!("Scenario({name}={repr})");
                let key =
                    resolve_key(&name).map_err(|m| raise_config(py, &m, Some(&origin), None))?;
                let value = toml_value(&v).map_err(|t| {
                    raise_config(
                        py,
                        &format!("`{}` must be a number or a name, not {t}", key.path()),
                        Some(&origin),
                        None,
                    )
                })?;
                let s =
                    Setting::from_value(key, &value, &origin).map_err(|e| config_error(py, &e))?;
                settings.push(s);
            }
        }
        Self::build(py, settings)
    }
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (overrides=None, **kwargs))]
    fn new(
        py: Python<'_>,
        overrides: Option<&Bound<'_, PyDict>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        guard(|| Self::with_overrides(py, Vec::new(), [overrides, kwargs]))
    }

    /// A scenario file (TOML, the paper's units; any subset of keys), then the
    /// overrides. Errors name the file and line, as the command line's do.
    #[staticmethod]
    #[pyo3(signature = (path, overrides=None, **kwargs))]
    fn from_toml(
        py: Python<'_>,
        path: PathBuf,
        overrides: Option<&Bound<'_, PyDict>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        guard(|| {
            let source = Source::read(&path).map_err(|e| config_error(py, &e))?;
            let settings = Scenario::settings(&source, &[]).map_err(|e| config_error(py, &e))?;
            Self::with_overrides(py, settings, [overrides, kwargs])
        })
    }

    /// A copy with more keys set (applied after this scenario's own).
    #[pyo3(signature = (overrides=None, **kwargs))]
    fn replace(
        &self,
        py: Python<'_>,
        overrides: Option<&Bound<'_, PyDict>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        guard(|| Self::with_overrides(py, self.settings.clone(), [overrides, kwargs]))
    }

    /// Every key's value as a complete scenario file.
    fn to_toml(&self) -> String {
        self.scenario.to_toml()
    }

    /// One key's value in its file unit (int for counts, str for names and "auto").
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let k = resolve_key(key).map_err(|m| raise_config(py, &m, None, None))?;
        value_to_py(py, k, (k.read)(&self.scenario))
    }

    /// Every key as ``section.key`` → value, in the files' order.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.scenario.values() {
            d.set_item(k.path(), value_to_py(py, k, v)?)?;
        }
        Ok(d)
    }

    /// The keys set on top of the defaults, in order, as `section.key` → value.
    fn overrides<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for s in &self.settings {
            d.set_item(s.key.path(), value_to_py(py, s.key, s.value)?)?;
        }
        Ok(d)
    }

    /// The plausibility warnings the command line prints for this scenario.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// ``robot.links``.
    #[getter]
    fn links(&self) -> usize {
        self.scenario.model.robot.links
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.scenario == other.scenario
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.overrides(py)?;
        if d.is_empty() {
            Ok("Scenario()".into())
        } else {
            Ok(format!("Scenario({})", d.repr()?))
        }
    }
}

// ---------------------------------------------------------------- the evaluator thread

type RequestKey = (BackendKind, Option<Precision>, Option<usize>, Option<Isa>);

struct Job {
    batch: Vec<Scenario>,
    reply: Sender<Result<Result<Vec<Outcome>, BackendError>, String>>,
}

/// The thread that owns an open backend (opening a GPU device and its
/// kernels costs seconds, so it is kept between calls).
#[derive(Clone)]
struct Worker {
    request: RequestKey,
    jobs: Sender<Job>,
    kind: BackendKind,
    describe: String,
}

static WORKER: Mutex<Option<Worker>> = Mutex::new(None);

type Opened = Result<Result<(BackendKind, String), BackendError>, String>;

fn start_worker(py: Python<'_>, request: RequestKey) -> PyResult<Worker> {
    let (opened_tx, opened_rx) = mpsc::channel::<Opened>();
    let (jobs, job_rx) = mpsc::channel::<Job>();
    std::thread::Builder::new()
        .name("pamsnake-evaluator".into())
        .spawn(move || {
            let opened = catch_unwind(|| {
                backends::open(Request {
                    backend: request.0,
                    precision: request.1,
                    threads: request.2,
                    lanes: request.3,
                })
            });
            let mut evaluator = match opened {
                Ok(Ok((e, _note))) => {
                    let _ = opened_tx.send(Ok(Ok((e.kind(), e.describe()))));
                    e
                }
                Ok(Err(e)) => {
                    let _ = opened_tx.send(Ok(Err(e)));
                    return;
                }
                Err(p) => {
                    let _ = opened_tx.send(Err(panic_text(p.as_ref())));
                    return;
                }
            };
            for job in job_rx {
                let r = catch_unwind(AssertUnwindSafe(|| {
                    evaluator.evaluate(&job.batch, &mut |_| {})
                }));
                let broken = r.is_err();
                let _ = job.reply.send(r.map_err(|p| panic_text(p.as_ref())));
                if broken {
                    // The evaluator may be in any state after a panic.
                    return;
                }
            }
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread: {e}")))?;
    let (kind, describe) = wait_for(py, opened_rx, || false)?
        .map_err(|p| {
            PyRuntimeError::new_err(format!("pamsnake panicked opening the backend: {p}"))
        })?
        .map_err(|e| backend_error(py, &e))?;
    Ok(Worker {
        request,
        jobs,
        kind,
        describe,
    })
}

/// The worker for `request`, started when there is none or it serves another request.
fn worker(py: Python<'_>, request: RequestKey, fresh: bool) -> PyResult<Worker> {
    if !fresh {
        let held = WORKER.lock().unwrap_or_else(|p| p.into_inner()).clone();
        if let Some(w) = held.filter(|w| w.request == request) {
            return Ok(w);
        }
    }
    let w = start_worker(py, request)?;
    *WORKER.lock().unwrap_or_else(|p| p.into_inner()) = Some(w.clone());
    Ok(w)
}

fn parse_request(
    py: Python<'_>,
    backend: &str,
    precision: Option<&str>,
    threads: Option<i64>,
    lanes: Option<&str>,
) -> PyResult<RequestKey> {
    let backend = match backend {
        "auto" => BackendKind::Auto,
        "cpu" => BackendKind::Cpu,
        "gpu" => BackendKind::Gpu,
        other => {
            return Err(raise_config(
                py,
                &format!("backend must be \"auto\", \"cpu\" or \"gpu\", not {other:?}"),
                None,
                None,
            ))
        }
    };
    let precision = match precision {
        None => None,
        Some("f64") => Some(Precision::F64),
        Some("f32") => Some(Precision::F32),
        Some(other) => {
            return Err(raise_config(
                py,
                &format!("precision must be \"f32\" or \"f64\", not {other:?}"),
                None,
                None,
            ))
        }
    };
    let threads = match threads {
        None => None,
        Some(t) if t >= 1 => {
            pamsnake::limits::check_threads(t as usize)
                .map_err(|m| raise_config(py, &m, None, None))?;
            Some(t as usize)
        }
        Some(t) => {
            return Err(raise_config(
                py,
                &format!("threads must be a whole number ≥ 1, not {t}"),
                None,
                None,
            ))
        }
    };
    let lanes = match lanes {
        None => None,
        Some(w) => Some(isa::parse_lanes(w).map_err(|m| raise_config(py, &m, None, None))?),
    };
    Ok((backend, precision, threads, lanes))
}

/// Evaluates `batch` in chunks on the worker for `request`; Ctrl-C raises
/// `KeyboardInterrupt` at once (the chunk in flight finishes in the
/// background, nothing after it runs).
fn run_batch(
    py: Python<'_>,
    request: RequestKey,
    batch: Vec<Scenario>,
    chunk: Option<usize>,
) -> PyResult<(Vec<Outcome>, String)> {
    let mut w = worker(py, request, false)?;
    let chunk = chunk.unwrap_or(match w.kind {
        BackendKind::Gpu => 4096,
        _ => 256,
    });
    let links = batch.iter().map(|s| s.model.robot.links).max().unwrap_or(2);
    pamsnake::limits::check_batch_memory("chunk", chunk as u64, links)
        .map_err(|m| raise_config(py, &m, None, None))?;
    let mut out = Vec::with_capacity(batch.len());
    let mut rest = batch;
    while !rest.is_empty() {
        let tail = rest.split_off(chunk.min(rest.len()));
        let part = std::mem::replace(&mut rest, tail);
        let (reply, rx) = mpsc::channel();
        let job = Job { batch: part, reply };
        if let Err(mpsc::SendError(job)) = w.jobs.send(job) {
            // The worker ended (after a panic): a fresh one takes the job.
            w = worker(py, request, true)?;
            w.jobs
                .send(job)
                .map_err(|_| PyRuntimeError::new_err("pamsnake's evaluator thread ended"))?;
        }
        let outcomes = wait_for(py, rx, || false)?
            .map_err(|p| {
                PyRuntimeError::new_err(format!(
                    "pamsnake panicked evaluating a batch (a bug; please report it): {p}"
                ))
            })?
            .map_err(|e| backend_error(py, &e))?;
        out.extend(outcomes);
    }
    Ok((out, w.describe))
}

// ---------------------------------------------------------------- evaluate

/// One design column as it came from Python.
enum Column {
    Float(Vec<f64>),
    Int(Vec<i64>),
    Bool(Vec<bool>),
    Other(Vec<Result<toml_edit::Value, String>>),
}

impl Column {
    fn from_py(v: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
            return Ok(Column::Float(a.as_array().to_vec()));
        }
        if let Ok(a) = v.extract::<PyReadonlyArray1<'_, i64>>() {
            return Ok(Column::Int(a.as_array().to_vec()));
        }
        if let Ok(a) = v.extract::<PyReadonlyArray1<'_, bool>>() {
            return Ok(Column::Bool(a.as_array().to_vec()));
        }
        let list = v.cast::<PyList>()?;
        Ok(Column::Other(list.iter().map(|x| toml_value(&x)).collect()))
    }

    fn len(&self) -> usize {
        match self {
            Column::Float(v) => v.len(),
            Column::Int(v) => v.len(),
            Column::Bool(v) => v.len(),
            Column::Other(v) => v.len(),
        }
    }

    fn value(&self, i: usize) -> Result<toml_edit::Value, String> {
        match self {
            Column::Float(v) => Ok(toml_edit::Value::from(v[i])),
            Column::Int(v) => Ok(toml_edit::Value::from(v[i])),
            Column::Bool(v) => Ok(toml_edit::Value::from(v[i])),
            Column::Other(v) => v[i].clone(),
        }
    }
}

/// What a design row became: a scenario, or why not.
enum Row {
    Design(Box<Scenario>),
    /// Refused by the scenario checks, with the derived h2 (mm) if any.
    Invalid(scenario::ConfigError, f64),
}

#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (scenario, keys, columns, rows, backend, precision, threads, lanes, derive_h2, invalid, chunk))]
fn evaluate<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    keys: Vec<String>,
    columns: Vec<Bound<'py, PyAny>>,
    rows: usize,
    backend: &str,
    precision: Option<&str>,
    threads: Option<i64>,
    lanes: Option<&str>,
    derive_h2: bool,
    invalid: &str,
    chunk: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let request = parse_request(py, backend, precision, threads, lanes)?;
        let skip = match invalid {
            "raise" => false,
            "skip" => true,
            other => {
                return Err(raise_config(
                    py,
                    &format!("invalid must be \"raise\" or \"skip\", not {other:?}"),
                    None,
                    None,
                ))
            }
        };
        if chunk == Some(0) {
            return Err(raise_config(py, "chunk must be at least 1", None, None));
        }
        let mut specs = Vec::with_capacity(keys.len());
        for (name, col) in keys.iter().zip(&columns) {
            let origin = format!("designs[{name:?}]");
            let key = resolve_key(name).map_err(|m| raise_config(py, &m, Some(&origin), None))?;
            if derive_h2 && key.path() == "robot.h2_mm" {
                return Err(raise_config(
                    py,
                    "h2_mm is derived from lm0 and ls0 when derive_h2=True; give lm0_mm and ls0_mm instead",
                    Some(&origin),
                    None,
                ));
            }
            if specs
                .iter()
                .any(|(k, _, _): &(&KeySpec, _, _)| k.path() == key.path())
            {
                return Err(raise_config(
                    py,
                    &format!("`{}` is given twice", key.path()),
                    Some(&origin),
                    None,
                ));
            }
            let column = Column::from_py(col)?;
            if column.len() != rows {
                return Err(raise_config(
                    py,
                    &format!(
                        "{} values, but the designs have {rows} rows (columns must have equal lengths)",
                        column.len()
                    ),
                    Some(&origin),
                    None,
                ));
            }
            specs.push((key, name.clone(), column));
        }
        let base = scenario.settings.clone();
        // Building the rows is pure Rust: without the GIL.
        let built: Vec<Row> = py
            .detach(|| {
                (0..rows)
                    .map(|i| {
                        let mut settings = base.clone();
                        for (key, name, column) in &specs {
                            let origin = format!("designs[{name:?}][{i}]");
                            let value = column.value(i).map_err(|t| {
                                scenario::ConfigError::at(
                                    &origin,
                                    None,
                                    format!("`{}` must be a number or a name, not {t}", key.path()),
                                )
                            });
                            match value.and_then(|v| Setting::from_value(key, &v, &origin)) {
                                Ok(s) => settings.push(s),
                                Err(e) => return Err(e),
                            }
                        }
                        if derive_h2 {
                            let h2 = pamsnake::space::derived_h2(&Scenario::assemble(&settings));
                            settings.push(h2);
                        }
                        Ok(match Scenario::build(&settings) {
                            Ok(l) => Row::Design(Box::new(l.scenario)),
                            Err(mut e) => {
                                // Say which row, also where the key at fault is not a column.
                                if !e
                                    .origin
                                    .as_deref()
                                    .is_some_and(|o| o.starts_with("designs["))
                                {
                                    let from = match (&e.origin, e.line) {
                                        (Some(o), Some(l)) => format!(" ({o}:{l})"),
                                        (Some(o), None) => format!(" ({o})"),
                                        _ => String::new(),
                                    };
                                    e.origin = Some(format!("designs row {i}{from}"));
                                    e.line = None;
                                }
                                let h2 = Scenario::assemble(&settings).model.robot.h2 * 1000.0;
                                Row::Invalid(e, h2)
                            }
                        })
                    })
                    .collect::<Result<Vec<Row>, scenario::ConfigError>>()
            })
            .map_err(|e| config_error(py, &e))?;
        let mut batch = Vec::new();
        let mut slot = Vec::with_capacity(rows);
        let mut h2 = Vec::with_capacity(rows);
        for r in built {
            match r {
                Row::Design(s) => {
                    h2.push(s.model.robot.h2 * 1000.0);
                    slot.push(Some(batch.len()));
                    batch.push(*s);
                }
                Row::Invalid(_, h) if skip => {
                    h2.push(h);
                    slot.push(None);
                }
                Row::Invalid(e, _) => {
                    return Err(config_error(py, &e));
                }
            }
        }
        let (outcomes, _describe) = if batch.is_empty() {
            (Vec::new(), String::new())
        } else {
            run_batch(py, request, batch, chunk)?
        };
        let d = PyDict::new(py);
        for m in &METRICS {
            let v: Vec<f64> = slot
                .iter()
                .map(|s| s.map_or(f64::NAN, |j| m.in_file_units(&outcomes[j].metrics)))
                .collect();
            d.set_item(m.column, PyArray1::from_vec(py, v))?;
        }
        let strs = |f: &dyn Fn(&Outcome) -> String, absent: &str| -> Vec<String> {
            slot.iter()
                .map(|s| s.map_or(absent.to_string(), |j| f(&outcomes[j])))
                .collect()
        };
        d.set_item("status", strs(&|o| o.status.name().to_string(), "skipped"))?;
        let failed: Vec<f64> = slot
            .iter()
            .map(|s| s.and_then(|j| outcomes[j].status.at()).unwrap_or(f64::NAN))
            .collect();
        d.set_item("failed_at_s", PyArray1::from_vec(py, failed))?;
        d.set_item(
            "integrator",
            strs(&|o| o.stats.integrator.name().to_string(), ""),
        )?;
        let ints = |f: &dyn Fn(&Outcome) -> u64| -> Vec<i64> {
            slot.iter()
                .map(|s| s.map_or(0, |j| f(&outcomes[j]) as i64))
                .collect()
        };
        d.set_item("steps", PyArray1::from_vec(py, ints(&|o| o.stats.steps)))?;
        d.set_item(
            "rejected_steps",
            PyArray1::from_vec(py, ints(&|o| o.stats.rejected_steps)),
        )?;
        d.set_item(
            "rhs_evaluations",
            PyArray1::from_vec(py, ints(&|o| o.stats.rhs_evaluations)),
        )?;
        if derive_h2 {
            d.set_item("h2_mm", PyArray1::from_vec(py, h2))?;
        }
        Ok(d)
    })
}

/// The one-line description of the backend `evaluate` would use.
#[pyfunction]
#[pyo3(signature = (backend="auto", precision=None, threads=None, lanes=None))]
fn describe_backend(
    py: Python<'_>,
    backend: &str,
    precision: Option<&str>,
    threads: Option<i64>,
    lanes: Option<&str>,
) -> PyResult<String> {
    guard(|| {
        let request = parse_request(py, backend, precision, threads, lanes)?;
        Ok(worker(py, request, false)?.describe)
    })
}

// ---------------------------------------------------------------- simulate

/// The trajectory of `simulate --trajectory` as columns: numbers (file
/// units; NaN where the CSV cell is empty) and the chains' state names.
#[pyfunction]
#[pyo3(signature = (scenario, every))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    every: u64,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        if every == 0 {
            return Err(raise_config(py, "every must be at least 1", None, None));
        }
        let s = scenario.scenario.clone();
        let model = s.model.clone();
        let rows = on_thread(
            py,
            || false,
            move || {
                let mut rows = Vec::new();
                let outcome = trajectory::simulate_recording(&s, every, true, |snap| {
                    rows.push(trajectory::row(&snap));
                });
                (rows, outcome)
            },
        )?;
        let (rows, outcome) = rows;
        let header = trajectory::header(&model);
        let d = PyDict::new(py);
        for (c, name) in header.iter().enumerate() {
            if name.starts_with("state") {
                let v: Vec<&str> = rows.iter().map(|r| r[c].as_str()).collect();
                d.set_item(name, v)?;
            } else {
                let v: Vec<f64> = rows
                    .iter()
                    .map(|r| match r[c].as_str() {
                        "" => f64::NAN,
                        t => t.parse::<f64>().unwrap_or(f64::NAN),
                    })
                    .collect();
                d.set_item(name, PyArray1::from_vec(py, v))?;
            }
        }
        let _ = outcome;
        Ok(d)
    })
}

// ---------------------------------------------------------------- optimize and sweep

/// Runs `pamsnake optimize …`, `pamsnake sweep …` or `pamsnake fit …` (the
/// words after the program name) on a thread: the first Ctrl-C stops it after the current
/// generation or chunk, with its outputs written, and raises
/// `KeyboardInterrupt`; a second one raises at once.
#[pyfunction]
fn run_command<'py>(py: Python<'py>, argv: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let words = std::iter::once("pamsnake".to_string()).chain(argv);
        let cli = <Cli as clap::Parser>::try_parse_from(words)
            .map_err(|e| raise_config(py, e.to_string().trim_end(), None, None))?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let make_stop = move || -> anyhow::Result<Arc<AtomicBool>> { Ok(Arc::clone(&flag)) };
        let mut signalled = 0;
        let on_signal = || {
            signalled += 1;
            stop.store(true, Ordering::SeqCst);
            signalled < 2
        };
        let d = PyDict::new(py);
        match cli.command {
            Command::Optimize(args) => {
                let r = on_thread(py, on_signal, move || {
                    pamsnake::cli::optimize::execute(args, &make_stop)
                })?
                .map_err(|e| command_error(py, &e))?;
                d.set_item("out", r.dir.clone())?;
                d.set_item("interrupted", r.interrupted)?;
                d.set_item("generations", r.generations)?;
                d.set_item("evaluations", r.evaluations)?;
                if r.interrupted {
                    return Err(PyKeyboardInterrupt::new_err(format!(
                        "interrupted after generation {} ({} evaluations); best.csv, table.md and run.json in {} describe what was done; continue with out={:?}, resume=True",
                        r.generations,
                        r.evaluations,
                        r.dir.display(),
                        r.dir.display().to_string()
                    )));
                }
            }
            Command::Sweep(args) => {
                let r = on_thread(py, on_signal, move || {
                    pamsnake::cli::sweep::execute(args, &make_stop)
                })?
                .map_err(|e| command_error(py, &e))?;
                d.set_item("out", r.dir.clone())?;
                d.set_item("interrupted", r.interrupted)?;
                d.set_item("rows", r.rows)?;
                d.set_item("total", r.total)?;
                if r.interrupted {
                    return Err(PyKeyboardInterrupt::new_err(format!(
                        "interrupted after {} of {} designs (all written to {}); continue with out={:?}, resume=True",
                        r.rows,
                        r.total,
                        r.dir.display(),
                        r.dir.display().to_string()
                    )));
                }
            }
            Command::Fit(args) => {
                let out = args.out.clone();
                on_thread(py, on_signal, move || pamsnake::cli::fit::run(args))?
                    .map_err(|e| command_error(py, &e))?;
                d.set_item("out", out)?;
            }
            Command::Sensitivity(args) => {
                let out = args.dir.clone();
                on_thread(py, on_signal, move || pamsnake::cli::sensitivity::run(args))?
                    .map_err(|e| command_error(py, &e))?;
                d.set_item("out", out)?;
            }
            _ => {
                return Err(raise_config(
                    py,
                    "run_command runs `optimize`, `sweep`, `fit` or `sensitivity`",
                    None,
                    None,
                ))
            }
        }
        Ok(d)
    })
}

/// Every per-design output column of `evaluate`, in order (metrics with
/// their units, then how the simulation ended and what it cost).
#[pyfunction]
fn outcome_columns() -> Vec<String> {
    pamsnake::report::outcome_header()
}

/// Every scenario key as `section.key`, in the schema's order.
#[pyfunction]
fn keys() -> Vec<String> {
    KEYS.iter().map(|k| k.path()).collect()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(describe_backend, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(run_command, m)?)?;
    m.add_function(wrap_pyfunction!(outcome_columns, m)?)?;
    m.add_function(wrap_pyfunction!(keys, m)?)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
