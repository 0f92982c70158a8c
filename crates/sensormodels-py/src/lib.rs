//! PyO3 glue for the sensormodels core, one file per domain as the core is split: validate,
//! borrow, release the GIL, call the core, wrap. Python defaults, file formats and messages
//! live in the `sensormodels` package; nothing here holds a model of its own, and every call
//! goes through [`errors::run`] (errors and panics become exceptions).

/// The extension's allocator: the system's returned each call's large buffers to the kernel
/// and faulted them in again on the next (a scan-to-scan match's local field and stack, ~9 MB:
/// 1,200 page faults a call, three quarters of its time); mimalloc keeps them. Measured on
/// consecutive FR079 / Intel pairs: match_scans 9.1 / 14.1 ms -> 4.7 / 4.8 ms, the same poses.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod beam;
mod beam_em;
mod errors;
mod features;
mod grid;
mod landmark;
mod likelihood_field;
mod map_matching;
mod matching;
mod motion;
mod options;
mod raycast;
mod resampling;
mod sonar;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::record_main_thread(m.py())?;
    grid::register(m)?;
    features::register(m)?;
    landmark::register(m)?;
    raycast::register(m)?;
    beam::register(m)?;
    beam_em::register(m)?;
    likelihood_field::register(m)?;
    map_matching::register(m)?;
    matching::register(m)?;
    motion::register(m)?;
    resampling::register(m)?;
    sonar::register(m)
}
