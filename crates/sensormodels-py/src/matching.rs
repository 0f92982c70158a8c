//! Glue of scan matching on the likelihood field (the search itself is the core's
//! `matching::match_scan`).

use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use sensormodels::grid::GridSpec;
use sensormodels::matching::{self, correlative};
use sensormodels::{Error, Pose2};

use crate::errors::{pose, run, run_long};
use crate::likelihood_field::{LikelihoodField, Params};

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
        let search = search(window, iterations, exhaustive);
        let m = run_long(py, work(a.len(), window, field.spec().resolution), || {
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
        Ok(matched(&m))
    }
}

/// The search of `window` = (linear, angular, angular step), `iterations` Gauss-Newton steps.
fn search(window: [f64; 3], iterations: usize, exhaustive: bool) -> matching::Search {
    matching::Search {
        window: correlative::Window {
            linear: window[0],
            angular: window[1],
            angular_step: window[2],
        },
        exhaustive,
        iterations,
    }
}

/// Beams times the exhaustive search's candidates: an upper bound on branch and bound's.
fn work(beams: usize, window: [f64; 3], resolution: f64) -> usize {
    let side = 2.0 * window[0] / resolution + 1.0;
    let candidates = (2.0 * window[1] / window[2] + 1.0) * side * side;
    (beams as f64 * candidates) as usize
}

fn matched(m: &matching::Match) -> Matched {
    let p = |q: Pose2| [q.x, q.y, q.theta];
    let fine = m.refined;
    (
        p(m.coarse),
        m.score,
        m.coarse_covariance,
        p(fine.pose),
        fine.covariance,
        fine.iterations,
        m.candidates,
    )
}

/// Scan-to-scan in one call: the readings matched around robot pose `guess` on the field of a
/// grid `spec` = (width, height, resolution, origin x, origin y) whose cells `blocked` (flat
/// row-major indices) are occupied, every other cell free; a `depth`-level stack; `window` and
/// `iterations` as `ScanMatcher.match_scan`'s.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn match_on_cells(
    py: Python<'_>,
    spec: (usize, usize, f64, f64, f64),
    blocked: PyReadonlyArray1<'_, i64>,
    params: PyRef<'_, Params>,
    depth: usize,
    angles: PyReadonlyArray1<'_, f64>,
    ranges: PyReadonlyArray1<'_, f64>,
    guess: [f64; 3],
    sensor_pose: [f64; 3],
    window: [f64; 3],
    iterations: usize,
) -> PyResult<Matched> {
    let (cells, a, r) = (blocked.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
    let params = params.inner;
    let m = run_long(py, work(a.len(), window, spec.2), || {
        let spec = GridSpec::new(spec.0, spec.1, spec.2, spec.3, spec.4)?;
        if depth == 0 || depth > 16 {
            return Err(Error::invalid(
                "depth",
                format!("{depth}; expected 1 to 16 levels"),
            ));
        }
        let mut mask = vec![false; spec.len()];
        for &k in cells {
            let slot = usize::try_from(k).ok().and_then(|k| mask.get_mut(k));
            *slot.ok_or_else(|| {
                Error::invalid(
                    "blocked",
                    format!("cell {k}; expected 0 to {}", spec.len() - 1),
                )
            })? = true;
        }
        let search = search(window, iterations, false);
        matching::match_on_blocked(
            spec,
            &mask,
            params,
            depth,
            a,
            r,
            pose(guess),
            pose(sensor_pose),
            &search,
        )
    })?;
    Ok(matched(&m))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ScanMatcher>()?;
    m.add_function(wrap_pyfunction!(match_on_cells, m)?)
}
