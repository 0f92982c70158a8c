//! The one conversion of core errors (and caught panics) into the exceptions of
//! `sensormodels.errors`, and [`run`] / [`run_long`], through which every call into the core
//! goes (the second also stops on Ctrl-C).

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::PyType;
use sensormodels::{interrupt, Error};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, OnceLock};
use std::thread::ThreadId;
use std::time::Duration;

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
        // Only a raised flag ends a call so, and the glue raises it with the signal's own
        // exception in hand; this is for a flag raised some other way.
        Ok(Error::Interrupted) => return PyKeyboardInterrupt::new_err("interrupted"),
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

/// What a call into the core ends in: its result, or the payload of a caught panic.
type Outcome<T> = std::thread::Result<sensormodels::Result<T>>;

/// How often the main thread looks at Python's signals while the core works: Ctrl-C stops a
/// call within this and one chunk of the core's work.
const POLL: Duration = Duration::from_millis(50);

/// The thread that imported the module, when it is Python's main thread: the one thread whose
/// calls can see Ctrl-C (Python runs signal handlers only there).
static MAIN_THREAD: OnceLock<ThreadId> = OnceLock::new();

/// Records the importing thread as the main thread if Python says it is.
pub fn record_main_thread(py: Python<'_>) -> PyResult<()> {
    let threading = py.import("threading")?;
    let main = threading.call_method0("main_thread")?;
    if threading.call_method0("current_thread")?.is(&main) {
        let _ = MAIN_THREAD.set(std::thread::current().id());
    }
    Ok(())
}

/// Runs `f` without the GIL; core errors and panics come back as exceptions, never as a crash.
/// For brief calls; a call whose work grows with its input goes through [`run_long`].
pub fn run<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> sensormodels::Result<T> + Send,
) -> PyResult<T> {
    finish(py, py.allow_threads(|| caught(f)), None)
}

/// Calls of at least this many items (rays, beams, cells, readings) are watched for Ctrl-C:
/// the hand-off to a pool thread cost 12-14 us on a trivial call here (0.5 us unwatched), under
/// 1% of such a call (benchmarks/interrupt.py); below it a call ends within milliseconds.
const WATCH_WORK: usize = 100_000;

/// [`run`] for a call of `work` items: on the main thread, and from [`WATCH_WORK`] items, a
/// signal's exception (Ctrl-C's KeyboardInterrupt) stops the call within [`POLL`] and one chunk.
pub fn run_long<T: Send>(
    py: Python<'_>,
    work: usize,
    f: impl FnOnce() -> sensormodels::Result<T> + Send,
) -> PyResult<T> {
    if work >= WATCH_WORK && MAIN_THREAD.get() == Some(&std::thread::current().id()) {
        let (outcome, raised) = watched(py, f);
        finish(py, outcome, raised)
    } else {
        run(py, f)
    }
}

/// The call's value, or its exception: a signal's, else the core's error, else the panic's.
fn finish<T>(py: Python<'_>, outcome: Outcome<T>, raised: Option<PyErr>) -> PyResult<T> {
    if let Some(exception) = raised {
        return Err(exception);
    }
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

fn caught<T>(f: impl FnOnce() -> sensormodels::Result<T>) -> Outcome<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
}

/// Runs `f` on a pool thread under an interrupt flag while this thread, without the GIL but
/// for a moment every [`POLL`], runs Python's signal handlers. An exception from one of them
/// raises the flag; the core stops at its next chunk, and the exception is what the call
/// raises (even if the work finished first: a signal is never lost).
fn watched<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> sensormodels::Result<T> + Send,
) -> (Outcome<T>, Option<PyErr>) {
    let flag = Arc::new(AtomicBool::new(false));
    let (tx, mut rx) = mpsc::sync_channel(1);
    let mut raised = None;
    let outcome = rayon::in_place_scope(|scope| {
        let worker_flag = flag.clone();
        scope.spawn(move |_| {
            // The receiver outlives the job: the send cannot fail.
            let _ = tx.send(interrupt::run_under(worker_flag, || caught(f)));
        });
        loop {
            // A Receiver is not Sync: it moves into the GIL-free wait and back out.
            let (received, back) = py.allow_threads(move || (rx.recv_timeout(POLL), rx));
            rx = back;
            match received {
                Ok(outcome) => return outcome,
                Err(RecvTimeoutError::Timeout) if raised.is_none() => {
                    if let Err(exception) = py.check_signals() {
                        flag.store(true, Ordering::Relaxed);
                        raised = Some(exception);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(Box::new("the worker ended without a result".to_string()));
                }
            }
        }
    });
    (outcome, raised)
}

/// A pose from its three numbers.
pub fn pose(p: [f64; 3]) -> sensormodels::Pose2 {
    sensormodels::Pose2::new(p[0], p[1], p[2])
}
