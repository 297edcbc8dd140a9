//! `wetdem._wetdem`: the Rust library as the Python package `wetdem` calls it (its own
//! Python layer, `wetdem/__init__.py`, turns the tables into numpy arrays or DataFrames).
//! A run or a study runs on a thread of its own with the GIL released; the caller's
//! thread wakes every 100 ms to pass on Python's signals (Ctrl-C in a notebook: the run
//! writes its checkpoint, then `KeyboardInterrupt` is raised) and the progress.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use wetdem::experiment::run::results::{read_table as rust_table, Column, RunResults, Table};
use wetdem::experiment::run::{execute, BackendChoice, RunError, RunOptions, Status};
use wetdem::experiment::scene::parse_scene;

create_exception!(
    _wetdem,
    SceneError,
    PyValueError,
    "A scene or study the CLI would refuse (exit 2): its message names the key, its line and what would be valid."
);
create_exception!(
    _wetdem,
    Unstable,
    PyRuntimeError,
    "A run that went numerically unstable (exit 3): where and when, after writing what the CLI writes."
);

/// A `RunError` as the Python exception of its exit code.
fn py_err(e: RunError) -> PyErr {
    match e {
        RunError::BadInput(m) => SceneError::new_err(m),
        RunError::Unstable(m) => Unstable::new_err(m),
        RunError::Interrupted(m) => pyo3::exceptions::PyKeyboardInterrupt::new_err(m),
        RunError::Other(m) => PyRuntimeError::new_err(m),
    }
}

fn backend_choice(backend: &str) -> PyResult<BackendChoice> {
    match backend {
        "auto" => Ok(BackendChoice::Auto),
        "cpu" => Ok(BackendChoice::Cpu),
        "gpu" => Ok(BackendChoice::Gpu { adapter: None }),
        b => Err(PyValueError::new_err(format!("backend '{b}': auto, cpu or gpu"))),
    }
}

/// Run `work` on a thread of its own while this one waits without the GIL, waking every
/// 100 ms to call `progress(fraction, rotations, n_g)` with the latest status and to check
/// Python's signals: on Ctrl-C (or an exception from `progress`) it raises `stop`, lets the
/// work write its checkpoint and end, and returns that exception.
fn wait_for<T: Send>(
    py: Python<'_>,
    stop: &Arc<AtomicBool>,
    status: &Arc<Mutex<Option<Status>>>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|s| {
        let handle = s.spawn(work);
        let mut interrupted = None;
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(100)));
            if interrupted.is_some() {
                continue;
            }
            // A Ctrl-C may land while Python waits here or while it runs the callback:
            // either way the work is told to checkpoint and stop, and the error is kept.
            let latest = *status.lock().unwrap();
            let called = match (progress, latest) {
                (Some(cb), Some(st)) => cb.call1((st.fraction, st.rotations, st.n_g)).map(|_| ()),
                _ => Ok(()),
            };
            if let Err(e) = called.and_then(|()| py.check_signals()) {
                stop.store(true, Ordering::SeqCst);
                interrupted = Some(e);
            }
        }
        let out = py.detach(|| handle.join()).map_err(|_| PyRuntimeError::new_err("the run's thread panicked"))?;
        match interrupted {
            Some(e) => Err(e),
            None => Ok(out),
        }
    })
}

/// The text of a built-in scene or study (`quick`, `paper-mm`, `study/quick`...).
#[pyfunction]
fn preset_text(name: &str) -> PyResult<String> {
    wetdem::experiment::presets::preset(name).map(str::to_string).ok_or_else(|| {
        let names: Vec<&str> = wetdem::experiment::presets::PRESETS.iter().map(|p| p.0).collect();
        SceneError::new_err(format!("no built-in scene '{name}': {}", names.join(", ")))
    })
}

/// Parse and validate a scene (its text and `key=value` overrides) as the CLI does.
#[pyfunction]
fn check_scene(name: &str, text: &str, overrides: Vec<String>) -> PyResult<()> {
    parse_scene(name, text, &overrides).map(|_| ()).map_err(|e| SceneError::new_err(format!("error: {e}")))
}

/// Run a scene (`wetdem run`): the output folder it wrote.
#[pyfunction]
#[pyo3(signature = (name, text, overrides, out=None, backend="auto", threads=None, resume=false, force=false, progress=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    name: &str,
    text: &str,
    overrides: Vec<String>,
    out: Option<PathBuf>,
    backend: &str,
    threads: Option<usize>,
    resume: bool,
    force: bool,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let (scene, src) = parse_scene(name, text, &overrides).map_err(|e| SceneError::new_err(format!("error: {e}")))?;
    let stop = Arc::new(AtomicBool::new(false));
    let status = Arc::new(Mutex::new(None));
    let seen = status.clone();
    let opts = RunOptions {
        out,
        force,
        quiet: true,
        threads,
        backend: backend_choice(backend)?,
        resume,
        stop: Some(stop.clone()),
        observer: Some(Arc::new(move |s| *seen.lock().unwrap() = Some(s))),
        ..Default::default()
    };
    let report = wait_for(py, &stop, &status, progress.as_ref(), || execute(&scene, &src, &opts))?;
    report.map(|r| r.dir.display().to_string()).map_err(py_err)
}

/// Run a study (`wetdem study`): its output folder. A finished run is kept, an
/// interrupted one continues from its checkpoint.
#[pyfunction]
#[pyo3(signature = (study, out=None, jobs=None, threads=1, backend="auto", progress=None))]
fn study(
    py: Python<'_>,
    study: &str,
    out: Option<PathBuf>,
    jobs: Option<usize>,
    threads: usize,
    backend: &str,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let st = wetdem::experiment::study::load_study(Path::new(study))
        .map_err(|e| SceneError::new_err(format!("error: {e}")))?;
    let out = out.unwrap_or_else(|| wetdem::experiment::study::default_out(&st));
    let stop = Arc::new(AtomicBool::new(false));
    let status = Arc::new(Mutex::new(None));
    let opts = wetdem::experiment::study::StudyOptions {
        out: out.clone(),
        jobs,
        only: None,
        threads,
        backend: backend_choice(backend)?,
        quiet: true,
        stop: Some(stop.clone()),
    };
    let done = wait_for(py, &stop, &status, progress.as_ref(), || wetdem::experiment::study::study(&st, &opts))?;
    done.map(|_| out.display().to_string()).map_err(py_err)
}

/// A table as Python values: `[(name, "f", bytes of f64) | (name, "s", [str])]`.
fn py_table<'py>(py: Python<'py>, t: &Table) -> PyResult<Vec<(String, &'static str, Py<PyAny>)>> {
    t.columns
        .iter()
        .map(|(name, col)| {
            Ok(match col {
                Column::Numbers(v) => {
                    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                    (name.clone(), "f", PyBytes::new(py, &bytes).into_any().unbind())
                }
                Column::Text(v) => (name.clone(), "s", v.clone().into_pyobject(py)?.into_any().unbind()),
            })
        })
        .collect()
}

/// One of wetdem's CSV tables (`study.csv`, `granule.csv`...).
#[pyfunction]
fn read_table<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Vec<(String, &'static str, Py<PyAny>)>> {
    let t = rust_table(&path).map_err(PyRuntimeError::new_err)?;
    py_table(py, &t)
}

/// A finished run's results (`experiment::run::results::RunResults`): summary (JSON text),
/// granule and state tables, bonds (ids and volumes as little-endian u32 and f64 bytes).
#[pyfunction]
fn load<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let r = RunResults::load(&dir).map_err(PyRuntimeError::new_err)?;
    let d = PyDict::new(py);
    d.set_item("dir", r.dir.display().to_string())?;
    d.set_item("summary", serde_json::to_string(&r.summary).unwrap_or_default())?;
    d.set_item("granule", py_table(py, &r.granule)?)?;
    d.set_item("state", py_table(py, &r.state)?)?;
    let a: Vec<u8> = r.bonds.iter().flat_map(|b| b.0.to_le_bytes()).collect();
    let b: Vec<u8> = r.bonds.iter().flat_map(|b| b.1.to_le_bytes()).collect();
    let v: Vec<u8> = r.bonds.iter().flat_map(|b| b.2.to_le_bytes()).collect();
    d.set_item("bonds", (PyBytes::new(py, &a), PyBytes::new(py, &b), PyBytes::new(py, &v)))?;
    Ok(d)
}

#[pymodule]
fn _wetdem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("Unstable", m.py().get_type::<Unstable>())?;
    m.add_function(wrap_pyfunction!(preset_text, m)?)?;
    m.add_function(wrap_pyfunction!(check_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(read_table, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    Ok(())
}
