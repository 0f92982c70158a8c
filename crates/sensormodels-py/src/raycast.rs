//! Glue of the ray casters and the distance transform.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sensormodels::raycast::{self, bresenham, cddt, exact, lut, marching, Obstacles, RayCast};
use sensormodels::Error;

use crate::errors::{pose, run, run_long};
use crate::grid::Grid;
use crate::options;

/// The blocked cells of `grid` for a caster of `max_range`, with the named policies.
fn obstacles(
    grid: &sensormodels::Grid,
    max_range: f64,
    unknown: &str,
    off_map: &str,
) -> sensormodels::Result<Obstacles> {
    let unknown = options::unknown_cells(unknown)?;
    Obstacles::new(grid, max_range, unknown, options::off_map_rays(off_map)?)
}

/// Distance (metres, float32) from each cell to the nearest blocked cell; inf where none.
#[pyfunction]
fn distance_transform<'py>(
    py: Python<'py>,
    grid: PyRef<'py, Grid>,
    unknown: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (spec, grid) = (*grid.inner.spec(), &grid.inner);
    let dist = run_long(py, spec.len(), || {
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
pub struct RayCaster {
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

/// The caster of `method` on `obs`.
fn build(
    obs: Obstacles,
    method: &str,
    theta_bins: usize,
    memory: u64,
) -> sensormodels::Result<Caster> {
    Ok(match method {
        "exact" => Caster::Method(Box::new(exact::Exact::new(obs))),
        "bresenham" => Caster::Method(Box::new(bresenham::Bresenham::new(obs))),
        "marching" => Caster::Method(Box::new(marching::Marching::new(obs))),
        "cddt" | "pcddt" => Caster::Method(Box::new(cddt::Cddt::new(
            obs,
            theta_bins,
            method == "pcddt",
            memory,
        )?)),
        "lut" => Caster::Lut(lut::Lut::new(obs, theta_bins, memory)?),
        other => {
            return Err(Error::invalid(
                "method",
                format!("{other:?}; expected one of 'exact', 'bresenham', 'marching', 'cddt', 'pcddt', 'lut'"),
            ))
        }
    })
}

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
        let work = grid.spec().len().saturating_mul(theta_bins.max(1));
        let caster = run_long(py, work, || {
            build(
                obstacles(grid, max_range, unknown, off_map)?,
                method,
                theta_bins,
                memory_limit,
            )
        })?;
        Ok(RayCaster { caster })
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
        let table = run(py, || {
            let obs = obstacles(grid, max_range, unknown, off_map)?;
            lut::Lut::from_parts(obs, theta_bins, index, table)
        })?;
        Ok(RayCaster {
            caster: Caster::Lut(table),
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
        let out = run_long(py, n.saturating_mul(k), || {
            let mut out = vec![0.0; n * k];
            raycast::cast_poses(caster, p, a, pose(sensor_pose), &mut out)?;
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
        let out = run_long(py, r.len() / 3, || {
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
    /// The method behind the caster.
    pub fn caster(&self) -> &dyn RayCast {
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
        let obs = obstacles(grid, max_range, unknown, "max_range")?;
        Ok(lut::estimate_bytes(&obs, theta_bins))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<RayCaster>()?;
    m.add_function(wrap_pyfunction!(distance_transform, m)?)?;
    m.add_function(wrap_pyfunction!(lut_bytes, m)?)
}
