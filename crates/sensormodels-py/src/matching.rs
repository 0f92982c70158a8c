//! Glue of scan matching on the likelihood field (the search itself is the core's
//! `matching::match_scan`).

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use sensormodels::error::check_len;
use sensormodels::matching::{self, correlative, local_grid};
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
            check_depth(depth)?;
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

/// A stack of 1 to 16 levels.
fn check_depth(depth: usize) -> sensormodels::Result<()> {
    if depth == 0 || depth > 16 {
        return Err(Error::invalid(
            "depth",
            format!("{depth}; expected 1 to 16 levels"),
        ));
    }
    Ok(())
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

/// The joins of a scan's end points (P, 2): each k (int64) whose end point and the one before
/// it are joined (the core's `matching::local_grid::joins`).
#[pyfunction]
fn joins<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    beams: PyReadonlyArray1<'py, i64>,
    ranges: PyReadonlyArray1<'py, f64>,
    angle_increment: f64,
    join: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let (beams, ranges) = (beams.as_slice()?, ranges.as_slice()?);
    let pts = scan_points(&points, beams, ranges);
    let out = run(py, || {
        let pts = pts?;
        Ok(local_grid::joins(
            &pts,
            beams,
            ranges,
            angle_increment,
            join,
        ))
    })?;
    let out: Vec<i64> = out.into_iter().map(|k| k as i64).collect();
    Ok(out.into_pyarray(py))
}

/// A reference scan's end points (P, 2) with the lines joining consecutive ones sampled every
/// `step` (the core's `matching::local_grid::joined_points`), (Q, 2).
#[pyfunction]
fn joined_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    beams: PyReadonlyArray1<'py, i64>,
    ranges: PyReadonlyArray1<'py, f64>,
    angle_increment: f64,
    join: f64,
    step: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (beams, ranges) = (beams.as_slice()?, ranges.as_slice()?);
    let pts = scan_points(&points, beams, ranges);
    let out = run(py, || {
        let pts = pts?;
        if !(step.is_finite() && step > 0.0) {
            return Err(Error::invalid(
                "step",
                format!("{step}; expected a positive number"),
            ));
        }
        Ok(local_grid::joined_points(
            &pts,
            beams,
            ranges,
            angle_increment,
            join,
            step,
        ))
    })?;
    let flat: Vec<f64> = out.iter().flat_map(|&(x, y)| [x, y]).collect();
    flat.into_pyarray(py).reshape([out.len(), 2])
}

/// Rows of a (N, 2) array as pairs.
fn pairs(points: &PyReadonlyArray2<'_, f64>) -> sensormodels::Result<Vec<(f64, f64)>> {
    let view = points.as_array();
    if view.ncols() != 2 {
        let text = format!("{} columns; expected 2", view.ncols());
        return Err(Error::invalid("points", text));
    }
    Ok(view.rows().into_iter().map(|r| (r[0], r[1])).collect())
}

/// A scan's end points (P, 2) as pairs, its beams' indices and readings one a point.
fn scan_points(
    points: &PyReadonlyArray2<'_, f64>,
    beams: &[i64],
    ranges: &[f64],
) -> sensormodels::Result<Vec<(f64, f64)>> {
    let pts = pairs(points)?;
    check_len("beams", beams, pts.len())?;
    check_len("ranges", ranges, pts.len())?;
    Ok(pts)
}

/// Scan-to-scan in one call: the readings matched around robot pose `guess` on the field of
/// the grid `margin` m around `points` (P, 2) at `resolution`, whose cells holding a point are
/// occupied and every other free; a `depth`-level stack; `window` and `iterations` as
/// `ScanMatcher.match_scan`'s.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn match_on_points(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    resolution: f64,
    margin: f64,
    params: PyRef<'_, Params>,
    depth: usize,
    angles: PyReadonlyArray1<'_, f64>,
    ranges: PyReadonlyArray1<'_, f64>,
    guess: [f64; 3],
    sensor_pose: [f64; 3],
    window: [f64; 3],
    iterations: usize,
) -> PyResult<Matched> {
    let pts = pairs(&points);
    let (a, r) = (angles.as_slice()?, ranges.as_slice()?);
    let params = params.inner;
    let m = run_long(py, work(a.len(), window, resolution), || {
        let pts = pts?;
        check_depth(depth)?;
        let (spec, mask) = local_grid::occupied_cells(&pts, resolution, margin)?;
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

/// The likelihood field `match_on_points` matches on, kept for many matches (a local map's,
/// with `ScanMatcher`): the grid `margin` m around `points` (P, 2) at `resolution`, the cells
/// holding a point occupied and every other free.
#[pyfunction]
fn field_on_points(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    resolution: f64,
    margin: f64,
    params: PyRef<'_, Params>,
) -> PyResult<LikelihoodField> {
    let pts = pairs(&points);
    let params = params.inner;
    let field = run(py, || {
        let (spec, mask) = local_grid::occupied_cells(&pts?, resolution, margin)?;
        sensormodels::models::likelihood_field::LikelihoodField::of_blocked(spec, &mask, params)
    })?;
    Ok(LikelihoodField { field })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ScanMatcher>()?;
    m.add_function(wrap_pyfunction!(joins, m)?)?;
    m.add_function(wrap_pyfunction!(joined_points, m)?)?;
    m.add_function(wrap_pyfunction!(field_on_points, m)?)?;
    m.add_function(wrap_pyfunction!(match_on_points, m)?)
}
