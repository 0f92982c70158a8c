//! The one conversion of core errors (and caught panics) into the exceptions of
//! `sensormodels.errors`, and [`run`], through which every call into the core goes.

use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::PyType;
use sensormodels::Error;

/// The exception class of `sensormodels.errors` named `name`.
fn error_class<'py>(
    py: Python<'py>,
    cell: &'static GILOnceCell<Py<PyType>>,
    name: &str,
) -> PyResult<Bound<'py, PyType>> {
    Ok(cell.import(py, "sensormodels.errors", name)?.clone())
}

/// A core error (`Ok`) or a caught panic's text (`Err`) as a Python exception.
pub fn to_py_err(py: Python<'_>, err: Result<Error, String>) -> PyErr {
    static INVALID: GILOnceCell<Py<PyType>> = GILOnceCell::new();
    static SHAPE: GILOnceCell<Py<PyType>> = GILOnceCell::new();
    static INTERNAL: GILOnceCell<Py<PyType>> = GILOnceCell::new();
    let (class, message) = match err {
        Ok(e @ Error::InvalidArgument { .. }) => (
            error_class(py, &INVALID, "InvalidArgumentError"),
            e.to_string(),
        ),
        Ok(e @ Error::Shape { .. }) => (error_class(py, &SHAPE, "ShapeError"), e.to_string()),
        Err(panic) => (
            error_class(py, &INTERNAL, "InternalError"),
            format!("internal error in the Rust core: {panic}"),
        ),
    };
    match class {
        Ok(class) => PyErr::from_type(class, message),
        Err(import_error) => import_error,
    }
}

/// Runs `f` without the GIL; core errors and panics come back as exceptions, never as a crash.
pub fn run<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> sensormodels::Result<T> + Send,
) -> PyResult<T> {
    let outcome = py.allow_threads(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    match outcome {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(e)) => Err(to_py_err(py, Ok(e))),
        Err(payload) => {
            let text = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(to_py_err(py, Err(text)))
        }
    }
}

/// A pose from its three numbers.
pub fn pose(p: [f64; 3]) -> sensormodels::Pose2 {
    sensormodels::Pose2::new(p[0], p[1], p[2])
}
