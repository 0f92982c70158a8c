//! Glue of the scan features ([PR] 6.6): one scan in, its lines, corners and doors out as
//! arrays (columns named in `sensormodels.features`).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sensormodels::features::{self, FeatureParams};

use crate::errors::run;

fn table<'py>(py: Python<'py>, rows: Vec<Vec<f64>>, width: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([n, width])?.into_any())
}

/// The extraction's parameters from Python's `FeatureParams` fields, in their order.
type Params = (
    f64,
    f64,
    f64,
    f64,
    f64,
    usize,
    f64,
    (f64, f64),
    f64,
    (f64, f64),
    f64,
    f64,
);

fn params(p: Params) -> FeatureParams {
    FeatureParams {
        min_range: p.0,
        max_range: p.1,
        break_distance: p.2,
        break_ratio: p.3,
        split_distance: p.4,
        min_points: p.5,
        min_length: p.6,
        corner_angle: p.7,
        corner_gap: p.8,
        door_width: p.9,
        door_alignment: p.10,
        door_offset: p.11,
    }
}

/// The features of one scan: a dict of "lines" (K, 13), "corners" (C, 5), "doors" (D, 5) and
/// "points" (how many beams were points).
#[pyfunction]
fn scan_features<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray1<'py, f64>,
    angles: PyReadonlyArray1<'py, f64>,
    settings: Params,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params(settings);
    let (r, a) = (ranges.as_slice()?, angles.as_slice()?);
    let f = run(py, || features::extract(r, a, &p))?;
    let lines = f
        .lines
        .iter()
        .map(|l| {
            let [vr, va, c] = l.covariance;
            vec![
                l.rho,
                l.alpha,
                vr,
                va,
                c,
                l.start[0],
                l.start[1],
                l.end[0],
                l.end[1],
                l.beams.0 as f64,
                l.beams.1 as f64,
                l.points as f64,
                l.rms,
            ]
        })
        .collect();
    let pair = |x: f64, y: f64, v: f64, l: (usize, usize)| vec![x, y, v, l.0 as f64, l.1 as f64];
    let corners = f
        .corners
        .iter()
        .map(|c| pair(c.x, c.y, c.angle, c.lines))
        .collect();
    let doors = f
        .doors
        .iter()
        .map(|d| pair(d.x, d.y, d.width, d.lines))
        .collect();
    let out = PyDict::new(py);
    out.set_item("lines", table(py, lines, 13)?)?;
    out.set_item("corners", table(py, corners, 5)?)?;
    out.set_item("doors", table(py, doors, 5)?)?;
    out.set_item("points", f.points)?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(scan_features, m)?)
}
