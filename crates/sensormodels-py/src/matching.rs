//! Glue of scan matching on the likelihood field (the search itself is the core's
//! `matching::match_scan`).

use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use sensormodels::matching::{self, correlative};
use sensormodels::{Error, Pose2};

use crate::errors::{pose, run, run_long};
use crate::likelihood_field::LikelihoodField;

/// A scan matcher on one likelihood field: the max-pooled stack built once.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct ScanMatcher {
    /// The model's field itself, shared (a field is tens of MB on a large map).
    field: Py<LikelihoodField>,
    pyramid: correlative::Pyramid,
}

/// What `ScanMatcher.match_scan` returns: the correlative pose, score and covariance, the
/// refined pose and covariance, Gauss-Newton steps, candidates scored.
type Matched = (
    [f64; 3],
    f64,
    [[f64; 3]; 3],
    [f64; 3],
    [[f64; 3]; 3],
    usize,
    usize,
);

#[pymethods]
impl ScanMatcher {
    #[new]
    fn new(py: Python<'_>, field: Py<LikelihoodField>, depth: usize) -> PyResult<Self> {
        let shared = &field.get().field;
        let pyramid = run(py, || {
            if depth == 0 || depth > 16 {
                return Err(Error::invalid(
                    "depth",
                    format!("{depth}; expected 1 to 16 levels"),
                ));
            }
            Ok(correlative::Pyramid::new(shared, depth))
        })?;
        Ok(ScanMatcher { field, pyramid })
    }

    /// Correlative search (branch and bound, or exhaustive) around robot pose `guess` in
    /// `window` = (linear, angular, angular step), then Gauss-Newton refinement (`iterations`
    /// 0 skips it).
    #[allow(clippy::too_many_arguments)]
    fn match_scan(
        &self,
        py: Python<'_>,
        angles: PyReadonlyArray1<'_, f64>,
        ranges: PyReadonlyArray1<'_, f64>,
        guess: [f64; 3],
        sensor_pose: [f64; 3],
        window: [f64; 3],
        iterations: usize,
        exhaustive: bool,
    ) -> PyResult<Matched> {
        let (a, r) = (angles.as_slice()?, ranges.as_slice()?);
        let (field, pyramid) = (&self.field.get().field, &self.pyramid);
        let search = matching::Search {
            window: correlative::Window {
                linear: window[0],
                angular: window[1],
                angular_step: window[2],
            },
            exhaustive,
            iterations,
        };
        // Beams times the exhaustive search's candidates: an upper bound on branch and bound's.
        let side = 2.0 * window[0] / field.spec().resolution + 1.0;
        let candidates = (2.0 * window[1] / window[2] + 1.0) * side * side;
        let m = run_long(py, (a.len() as f64 * candidates) as usize, || {
            let points = field.scan_points(a, r)?;
            matching::match_scan(
                field,
                pyramid,
                &points,
                pose(guess),
                pose(sensor_pose),
                &search,
            )
        })?;
        let p = |q: Pose2| [q.x, q.y, q.theta];
        let fine = m.refined;
        Ok((
            p(m.coarse),
            m.score,
            m.coarse_covariance,
            p(fine.pose),
            fine.covariance,
            fine.iterations,
            m.candidates,
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ScanMatcher>()
}
