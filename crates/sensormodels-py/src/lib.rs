//! PyO3 glue for the sensormodels core: validate, borrow, release the GIL, call the core, wrap.
//! Python defaults, file formats and messages live in the `sensormodels` package; nothing here
//! holds a model of its own.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArrayDyn, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::PyType;
use sensormodels::grid::GridSpec;
use sensormodels::mapping::{self, InverseSensorModel, ScanBatch};
use sensormodels::models::{beam, beam_em as em, beam_table, motion_odometry, motion_velocity};
use sensormodels::raycast::{
    self, bresenham, cddt, exact, lut, marching, Obstacles, OffMap, RayCast, Unknown,
};
use sensormodels::resampling;
use sensormodels::{Error, Frame, Pose2};

mod likelihood_field;

/// The exception class of `sensormodels.errors` named `name`.
fn error_class<'py>(
    py: Python<'py>,
    cell: &'static GILOnceCell<Py<PyType>>,
    name: &str,
) -> PyResult<Bound<'py, PyType>> {
    Ok(cell.import(py, "sensormodels.errors", name)?.clone())
}

/// The one conversion of core errors (and caught panics) into Python exceptions.
fn to_py_err(py: Python<'_>, err: Result<Error, String>) -> PyErr {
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
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> sensormodels::Result<T> + Send) -> PyResult<T> {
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

fn frame_from_name(name: &str) -> sensormodels::Result<Frame> {
    match name {
        "sensor" => Ok(Frame::Sensor),
        "robot" => Ok(Frame::Robot),
        "world" => Ok(Frame::World),
        other => Err(Error::invalid(
            "frame",
            format!("{other:?}; expected 'sensor', 'robot' or 'world'"),
        )),
    }
}

/// End points `(N, K, 2)` of K beams from N poses; see `sensormodels.geometry.end_points`.
#[pyfunction]
fn end_points<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    angles: PyReadonlyArray1<'py, f64>,
    ranges: PyReadonlyArrayDyn<'py, f64>,
    frame: &str,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (n, k) = (poses.shape()[0], angles.len());
    let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
    let flat = run(py, || {
        let frame = frame_from_name(frame)?;
        sensormodels::geometry::end_points(
            p,
            Pose2::new(sensor_pose[0], sensor_pose[1], sensor_pose[2]),
            a,
            r,
            frame,
        )
    })?;
    flat.into_pyarray(py).reshape([n, k, 2])
}

/// Adds the inverse-sensor-model log-odds of M scans to `log_odds` in place ([PR] Table 9.1).
/// Returns (hits, cleared, skipped, off_grid_updates).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn accumulate_scans<'py>(
    py: Python<'py>,
    mut log_odds: PyReadwriteArray2<'py, f32>,
    resolution: f64,
    origin: [f64; 2],
    ranges: PyReadonlyArray2<'py, f64>,
    angles: PyReadonlyArray1<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    model: [f64; 5],
) -> PyResult<(usize, usize, usize, usize)> {
    let (height, width) = (log_odds.shape()[0], log_odds.shape()[1]);
    let cells = log_odds.as_slice_mut()?;
    let batch = ScanBatch {
        ranges: ranges.as_slice()?,
        angles: angles.as_slice()?,
        poses: poses.as_slice()?,
        sensor_pose: Pose2::new(sensor_pose[0], sensor_pose[1], sensor_pose[2]),
    };
    let model = InverseSensorModel {
        log_odds_occupied: model[0] as f32,
        log_odds_free: model[1] as f32,
        range_min: model[2],
        range_max: model[3],
        clear_range: model[4],
    };
    let counts = run(py, || {
        let spec = GridSpec::new(width, height, resolution, origin[0], origin[1])?;
        mapping::accumulate_scans(cells, &spec, &batch, &model)
    })?;
    Ok((
        counts.hits,
        counts.cleared,
        counts.skipped,
        counts.off_grid_updates,
    ))
}

/// The core's occupancy grid of cell states (0 free, 1 occupied, 2 unknown), rows from the bottom.
#[pyclass(frozen, module = "sensormodels._core")]
struct Grid {
    inner: sensormodels::Grid,
}

#[pymethods]
impl Grid {
    #[new]
    fn new(
        py: Python<'_>,
        states: PyReadonlyArray2<'_, u8>,
        resolution: f64,
        origin: [f64; 2],
    ) -> PyResult<Self> {
        let (height, width) = (states.shape()[0], states.shape()[1]);
        let codes = states.as_slice()?;
        let inner = run(py, || {
            let spec = GridSpec::new(width, height, resolution, origin[0], origin[1])?;
            sensormodels::Grid::from_codes(spec, codes)
        })?;
        Ok(Grid { inner })
    }

    /// Cell counts (free, occupied, unknown).
    fn counts(&self) -> (usize, usize, usize) {
        let [f, o, u] = self.inner.counts();
        (f, o, u)
    }

    /// (width, height) in cells.
    #[getter]
    fn size(&self) -> (usize, usize) {
        (self.inner.spec().width, self.inner.spec().height)
    }
}

fn obstacles(
    grid: &sensormodels::Grid,
    max_range: f64,
    unknown: &str,
    off_map: &str,
) -> sensormodels::Result<Obstacles> {
    let unknown = match unknown {
        "occupied" => Unknown::Occupied,
        "free" => Unknown::Free,
        other => {
            return Err(Error::invalid(
                "unknown",
                format!("{other:?}; expected 'occupied' or 'free'"),
            ))
        }
    };
    let off_map = match off_map {
        "max_range" => OffMap::MaxRange,
        "hit" => OffMap::Hit,
        other => {
            return Err(Error::invalid(
                "off_map",
                format!("{other:?}; expected 'max_range' or 'hit'"),
            ))
        }
    };
    Obstacles::new(grid, max_range, unknown, off_map)
}

/// Distance (metres, float32) from each cell to the nearest blocked cell; inf where none.
#[pyfunction]
fn distance_transform<'py>(
    py: Python<'py>,
    grid: PyRef<'py, Grid>,
    unknown: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (spec, grid) = (*grid.inner.spec(), &grid.inner);
    let dist = run(py, || {
        let obs = obstacles(grid, 1.0, unknown, "max_range")?;
        let mut d =
            sensormodels::distance::distance_transform(obs.blocked(), spec.width, spec.height);
        let res = spec.resolution as f32;
        d.iter_mut().for_each(|v| *v *= res);
        Ok(d)
    })?;
    dist.into_pyarray(py).reshape([spec.height, spec.width])
}

/// A ray caster of one method on one grid; see `sensormodels.RayCaster`.
#[pyclass(frozen, module = "sensormodels._core")]
struct RayCaster {
    caster: Caster,
}

enum Caster {
    /// Any method without state to save.
    Method(Box<dyn RayCast>),
    /// The lookup table, kept as its type so that its parts can be saved.
    Lut(lut::Lut),
}

/// What `lut_parts` returns: (theta_bins, index, table).
type LutParts<'py> = (usize, Bound<'py, PyArray1<u32>>, Bound<'py, PyArray1<u16>>);

#[pymethods]
impl RayCaster {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        grid: PyRef<'_, Grid>,
        method: &str,
        max_range: f64,
        unknown: &str,
        off_map: &str,
        theta_bins: usize,
        memory_limit: u64,
    ) -> PyResult<Self> {
        let grid = &grid.inner;
        run(py, || {
            let obs = obstacles(grid, max_range, unknown, off_map)?;
            let caster = match method {
                "exact" => Caster::Method(Box::new(exact::Exact::new(obs))),
                "bresenham" => Caster::Method(Box::new(bresenham::Bresenham::new(obs))),
                "marching" => Caster::Method(Box::new(marching::Marching::new(obs))),
                "cddt" | "pcddt" => Caster::Method(Box::new(cddt::Cddt::new(obs, theta_bins, method == "pcddt")?)),
                "lut" => Caster::Lut(lut::Lut::new(obs, theta_bins, memory_limit)?),
                other => {
                    return Err(Error::invalid(
                        "method",
                        format!("{other:?}; expected one of 'exact', 'bresenham', 'marching', 'cddt', 'pcddt', 'lut'"),
                    ))
                }
            };
            Ok(RayCaster { caster })
        })
    }

    /// A `lut` caster from a saved table.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn from_lut<'py>(
        py: Python<'py>,
        grid: PyRef<'py, Grid>,
        max_range: f64,
        unknown: &str,
        off_map: &str,
        theta_bins: usize,
        index: PyReadonlyArray1<'py, u32>,
        table: PyReadonlyArray1<'py, u16>,
    ) -> PyResult<Self> {
        let (index, table) = (index.as_slice()?.to_vec(), table.as_slice()?.to_vec());
        let grid = &grid.inner;
        run(py, || {
            let obs = obstacles(grid, max_range, unknown, off_map)?;
            let table = lut::Lut::from_parts(obs, theta_bins, index, table)?;
            Ok(RayCaster {
                caster: Caster::Lut(table),
            })
        })
    }

    /// Ranges (N, K) of K beams from N poses, the mounting pose composed first.
    fn cast<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        sensor_pose: [f64; 3],
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, k) = (poses.shape()[0], angles.len());
        let (p, a) = (poses.as_slice()?, angles.as_slice()?);
        let caster = self.caster();
        let out = run(py, || {
            let mut out = vec![0.0; n * k];
            raycast::cast_poses(
                caster,
                p,
                a,
                Pose2::new(sensor_pose[0], sensor_pose[1], sensor_pose[2]),
                &mut out,
            )?;
            Ok(out)
        })?;
        out.into_pyarray(py).reshape([n, k])
    }

    /// Ranges (M,) of M rays (x, y, theta).
    fn cast_rays<'py>(
        &self,
        py: Python<'py>,
        rays: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = rays.as_slice()?;
        let caster = self.caster();
        let out = run(py, || {
            let mut out = vec![0.0; r.len() / 3];
            raycast::cast_rays(caster, r, &mut out)?;
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Bytes the caster holds.
    fn bytes(&self) -> usize {
        self.caster().bytes()
    }

    /// (theta_bins, index, table) of a `lut` caster, for saving; None for other methods.
    fn lut_parts<'py>(&self, py: Python<'py>) -> Option<LutParts<'py>> {
        match &self.caster {
            Caster::Lut(t) => {
                let (bins, index, table) = t.parts();
                Some((
                    bins,
                    PyArray1::from_slice(py, index),
                    PyArray1::from_slice(py, table),
                ))
            }
            Caster::Method(_) => None,
        }
    }
}

impl RayCaster {
    fn caster(&self) -> &dyn RayCast {
        match &self.caster {
            Caster::Method(m) => m.as_ref(),
            Caster::Lut(t) => t,
        }
    }
}

/// Bytes a `lut` would need for this grid, policy and heading count.
#[pyfunction]
fn lut_bytes(
    py: Python<'_>,
    grid: PyRef<'_, Grid>,
    max_range: f64,
    unknown: &str,
    theta_bins: usize,
) -> PyResult<u64> {
    let grid = &grid.inner;
    run(py, || {
        Ok(lut::estimate_bytes(
            &obstacles(grid, max_range, unknown, "max_range")?,
            theta_bins,
        ))
    })
}

fn beam_params(params: [f64; 7], z_small: Option<f64>) -> beam::BeamParams {
    beam::BeamParams {
        z_hit: params[0],
        z_short: params[1],
        z_max: params[2],
        z_rand: params[3],
        sigma_hit: params[4],
        lambda_short: params[5],
        max_range: params[6],
        max_mode: z_small.map_or(beam::MaxRange::PointMass, beam::MaxRange::Uniform),
    }
}

/// log p(z | z*) of [PR] Table 6.1 for paired 1-D arrays; `z_small` None = point mass.
#[pyfunction]
fn beam_logpdf<'py>(
    py: Python<'py>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
    params: [f64; 7],
    z_small: Option<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b) = (z.as_slice()?, z_exp.as_slice()?);
    let out = run(py, || {
        let mut out = vec![0.0; a.len()];
        beam::logpdf_many(&beam_params(params, z_small), a, b, &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// Log densities (M, 4) of the causes hit, short, max, rand.
#[pyfunction]
fn beam_log_components<'py>(
    py: Python<'py>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
    params: [f64; 7],
    z_small: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (a, b) = (z.as_slice()?, z_exp.as_slice()?);
    let out = run(py, || {
        let mut out = vec![0.0; 4 * a.len()];
        beam::log_components_many(&beam_params(params, z_small), a, b, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([a.len(), 4])
}

/// EM fit of the beam model ([PR] Table 6.2, corrected; see the core's `beam_em`): returns
/// (params, iterations, converged, trace).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn beam_em<'py>(
    py: Python<'py>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
    start: [f64; 7],
    z_small: Option<f64>,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> PyResult<([f64; 6], usize, bool, Vec<f64>)> {
    let (a, b) = (z.as_slice()?, z_exp.as_slice()?);
    let fit = run(py, || {
        em::fit(
            a,
            b,
            beam_params(start, z_small),
            max_iterations,
            tolerance,
            accelerate,
        )
    })?;
    let p = fit.params;
    Ok((
        [
            p.z_hit,
            p.z_short,
            p.z_max,
            p.z_rand,
            p.sigma_hit,
            p.lambda_short,
        ],
        fit.iterations,
        fit.converged,
        fit.trace,
    ))
}

/// The beam model's log p(z | z*) precomputed on a (z, z*) grid of step `delta` metres.
#[pyclass(frozen, module = "sensormodels._core")]
struct BeamTable {
    table: beam_table::BeamTable,
}

#[pymethods]
impl BeamTable {
    #[new]
    fn new(
        py: Python<'_>,
        params: [f64; 7],
        z_small: Option<f64>,
        delta: f64,
        memory_limit: u64,
    ) -> PyResult<Self> {
        let table = run(py, || {
            beam_table::BeamTable::new(&beam_params(params, z_small), delta, memory_limit)
        })?;
        Ok(BeamTable { table })
    }

    /// Bytes held by the table.
    #[getter]
    fn nbytes(&self) -> usize {
        self.table.bytes()
    }

    /// The table's step, metres.
    #[getter]
    fn delta(&self) -> f64 {
        self.table.delta()
    }
}

/// Sum over beams of log p(z | x, m) for N poses, z* cast by `caster` ([PR] Table 6.1), with
/// the exact density or `table`, optional beam skipping `(distance, threshold,
/// error_threshold)`; returns the log-likelihoods and the number of beams used.
#[pyfunction]
#[pyo3(signature = (caster, poses, sensor_pose, angles, ranges, params, z_small, tempering, table=None, skip=None))]
#[allow(clippy::too_many_arguments)]
fn beam_scan_log_likelihood<'py>(
    py: Python<'py>,
    caster: PyRef<'py, RayCaster>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    angles: PyReadonlyArray1<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    params: [f64; 7],
    z_small: Option<f64>,
    tempering: f64,
    table: Option<PyRef<'py, BeamTable>>,
    skip: Option<[f64; 3]>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, usize)> {
    let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
    let cast = caster.caster();
    let params = beam_params(params, z_small);
    let density = match &table {
        Some(t) => beam::Density::Table(&t.table),
        None => beam::Density::Exact(&params),
    };
    let skip = skip.map(|[distance, threshold, error_threshold]| beam::BeamSkip {
        distance,
        threshold,
        error_threshold,
    });
    let (out, used) = run(py, || {
        let mut out = vec![0.0; p.len() / 3];
        let mount = Pose2::new(sensor_pose[0], sensor_pose[1], sensor_pose[2]);
        let used =
            beam::scan_log_likelihood(density, cast, p, mount, a, r, tempering, skip, &mut out)?;
        Ok((out, used))
    })?;
    Ok((out.into_pyarray(py), used))
}

/// Poses moved by an odometry motion with sampled noise ([PR] Table 5.6).
#[pyfunction]
fn odometry_sample<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    motion: [f64; 3],
    alphas: [f64; 4],
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = poses.as_slice()?;
    let n = p.len() / 3;
    let out = run(py, || {
        let mut out = vec![0.0; p.len()];
        motion_odometry::sample(
            &noise(alphas),
            p,
            Pose2::new(motion[0], motion[1], motion[2]),
            seed,
            &mut out,
        )?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([n, 3])
}

/// Poses moved by a velocity control (v, w) held for dt, with sampled noise ([PR] Table 5.3).
#[pyfunction]
fn velocity_sample<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    control: (f64, f64),
    dt: f64,
    alphas: [f64; 6],
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = poses.as_slice()?;
    let n = p.len() / 3;
    let noise = motion_velocity::VelocityNoise(alphas);
    let out = run(py, || {
        let mut out = vec![0.0; p.len()];
        motion_velocity::sample(&noise, p, control, dt, seed, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([n, 3])
}

/// log p(after | control, before) ([PR] Table 5.1) for paired poses.
#[pyfunction]
fn velocity_logpdf<'py>(
    py: Python<'py>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    control: (f64, f64),
    dt: f64,
    alphas: [f64; 6],
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (b, a) = (before.as_slice()?, after.as_slice()?);
    let noise = motion_velocity::VelocityNoise(alphas);
    let out = run(py, || {
        let mut out = vec![0.0; b.len() / 3];
        motion_velocity::logpdf(&noise, b, a, control, dt, &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// The velocities (v, w, gamma) that move each `before` pose to its `after` pose in dt.
#[pyfunction]
fn velocity_controls<'py>(
    py: Python<'py>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    dt: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (b, a) = (before.as_slice()?, after.as_slice()?);
    if a.len() != b.len() {
        return Err(to_py_err(
            py,
            Ok(Error::invalid("after", "expected as many poses as before")),
        ));
    }
    let out: Vec<f64> = b
        .chunks_exact(3)
        .zip(a.chunks_exact(3))
        .flat_map(|(p, q)| {
            motion_velocity::controls(Pose2::from_slice(p), Pose2::from_slice(q), dt)
        })
        .collect();
    out.into_pyarray(py).reshape([b.len() / 3, 3])
}

/// Indices of `count` particles drawn by low-variance resampling ([PR] Table 4.4).
#[pyfunction]
fn low_variance_resample<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray1<'py, f64>,
    offset: f64,
    count: usize,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let w = weights.as_slice()?;
    let out = run(py, || {
        let mut out = vec![0usize; count];
        resampling::low_variance(w, offset, &mut out)?;
        Ok(out.into_iter().map(|i| i as i64).collect::<Vec<_>>())
    })?;
    Ok(out.into_pyarray(py))
}

/// The KLD bound on the sample size for 0, 1, .., `max_bins` occupied bins (Fox 2003).
#[pyfunction]
fn kld_sample_sizes<'py>(
    py: Python<'py>,
    max_bins: usize,
    epsilon: f64,
    z: f64,
) -> Bound<'py, PyArray1<f64>> {
    (0..=max_bins)
        .map(|k| resampling::kld_sample_size(k, epsilon, z))
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

/// log p(after | motion, before) ([PR] Table 5.5) for paired poses.
#[pyfunction]
fn odometry_logpdf<'py>(
    py: Python<'py>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    motion: [f64; 3],
    alphas: [f64; 4],
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b) = (before.as_slice()?, after.as_slice()?);
    let out = run(py, || {
        let mut out = vec![0.0; a.len() / 3];
        motion_odometry::logpdf(
            &noise(alphas),
            a,
            b,
            Pose2::new(motion[0], motion[1], motion[2]),
            &mut out,
        )?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

fn noise(alphas: [f64; 4]) -> motion_odometry::OdometryNoise {
    let [alpha1, alpha2, alpha3, alpha4] = alphas;
    motion_odometry::OdometryNoise {
        alpha1,
        alpha2,
        alpha3,
        alpha4,
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(distance_transform, m)?)?;
    m.add_function(wrap_pyfunction!(beam_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(beam_log_components, m)?)?;
    m.add_function(wrap_pyfunction!(beam_scan_log_likelihood, m)?)?;
    m.add_class::<BeamTable>()?;
    m.add_function(wrap_pyfunction!(beam_em, m)?)?;
    m.add_function(wrap_pyfunction!(lut_bytes, m)?)?;
    m.add_class::<RayCaster>()?;
    m.add_function(wrap_pyfunction!(end_points, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate_scans, m)?)?;
    m.add_class::<Grid>()?;
    m.add_class::<likelihood_field::LikelihoodField>()?;
    m.add_class::<likelihood_field::ScanMatcher>()?;
    m.add_function(wrap_pyfunction!(odometry_sample, m)?)?;
    m.add_function(wrap_pyfunction!(odometry_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(low_variance_resample, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_sample, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_controls, m)?)?;
    m.add_function(wrap_pyfunction!(kld_sample_sizes, m)?)?;
    Ok(())
}
