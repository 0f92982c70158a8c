//! Glue of the beam model's EM ([PR] Table 6.2, corrected; see the core's `em`): the fit of
//! readings in memory, and the same EM over readings spread over many machines — a chunk of
//! readings held where it is summed ([`EmChunk`], on a Dask worker), and the EM driven by a
//! Python source of sums ([`beam_em_with`], `sensormodels.fleet`'s), whose sums the core adds.

use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use sensormodels::models::beam::em::{self, LawSum, PairSum, PassSum, Sum2, Sums, Totals};
use sensormodels::models::beam::BeamParams;
use sensormodels::Error;

use crate::beam::Params;
use crate::errors::{run, run_long, to_py_err};

/// EM fit of the beam model from `start` to readings in memory: returns (params, iterations,
/// converged, trace).
#[pyfunction]
pub fn beam_em<'py>(
    py: Python<'py>,
    start: PyRef<'py, Params>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> PyResult<(Params, usize, bool, Vec<f64>)> {
    let (a, b, p) = (z.as_slice()?, z_exp.as_slice()?, start.inner);
    let fit = run_long(py, a.len().saturating_mul(max_iterations), || {
        em::fit(a, b, p, max_iterations, tolerance, accelerate)
    })?;
    Ok(fit_values(fit))
}

/// The pooled EM fit of several logs' readings (each at its laser's max range, its readings
/// weighted by `weights`, default 1) from `start`: returns (params, iterations, converged,
/// trace).
#[pyfunction]
#[pyo3(signature = (start, z, z_exp, max_range, max_iterations, tolerance, accelerate, weights=None))]
#[allow(clippy::too_many_arguments)]
pub fn beam_em_pooled<'py>(
    py: Python<'py>,
    start: PyRef<'py, Params>,
    z: Vec<PyReadonlyArray1<'py, f64>>,
    z_exp: Vec<PyReadonlyArray1<'py, f64>>,
    max_range: Vec<f64>,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
    weights: Option<Vec<f64>>,
) -> PyResult<(Params, usize, bool, Vec<f64>)> {
    let z: Vec<&[f64]> = z.iter().map(|a| a.as_slice()).collect::<Result<_, _>>()?;
    let z_exp: Vec<&[f64]> = z_exp
        .iter()
        .map(|a| a.as_slice())
        .collect::<Result<_, _>>()?;
    let (p, work) = (start.inner, z.iter().map(|a| a.len()).sum::<usize>());
    let fit = run_long(py, work.saturating_mul(max_iterations), || {
        if z.len() != z_exp.len() || z.len() != max_range.len() {
            let text = format!(
                "{} logs' readings, {} of expected ranges, {} max ranges",
                z.len(),
                z_exp.len(),
                max_range.len()
            );
            return Err(Error::invalid("z, z_exp, max_range", text));
        }
        let logs = (0..z.len())
            .map(|k| em::Readings::new(z[k], z_exp[k], max_range[k]))
            .collect::<sensormodels::Result<Vec<_>>>()?;
        let mut pooled = match weights {
            Some(w) => em::Pooled::weighted(logs, w)?,
            None => em::Pooled::new(logs),
        };
        em::fit_with(&mut pooled, p, max_iterations, tolerance, accelerate)
    })?;
    Ok(fit_values(fit))
}

fn fit_values(fit: em::EmFit) -> (Params, usize, bool, Vec<f64>) {
    let params = Params { inner: fit.params };
    (params, fit.iterations, fit.converged, fit.trace)
}

/// Readings (valid, clipped to `max_range`) with their expected ranges, held where they are
/// summed: the beam EM's sums at given parameters, the last E-step's responsibilities kept
/// for the M-step's passes. Sums come as (hi, lo) pairs ([`Sum2`]): E-step 20 numbers, a pass
/// 4 (the sigma law's 12). Pickled as its data (the responsibilities are remade where it lands).
#[pyclass(module = "sensormodels._core", name = "BeamEmChunk")]
pub struct EmChunk {
    inner: em::Readings<'static>,
}

#[pymethods]
impl EmChunk {
    #[new]
    fn new(
        py: Python<'_>,
        z: PyReadonlyArray1<'_, f64>,
        z_exp: PyReadonlyArray1<'_, f64>,
        max_range: f64,
    ) -> PyResult<Self> {
        let (a, b) = (z.as_slice()?.to_vec(), z_exp.as_slice()?.to_vec());
        let inner = run(py, || em::Readings::new(a, b, max_range))?;
        Ok(EmChunk { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.readings()
    }

    /// The E-step's sums at `params`.
    fn expectation(&mut self, py: Python<'_>, params: PyRef<'_, Params>) -> PyResult<Vec<f64>> {
        let (p, n, inner) = (params.inner, self.inner.readings(), &mut self.inner);
        let totals = run_long(py, n, || inner.expectation(&p))?;
        Ok(totals.to_array().to_vec())
    }

    /// The sigma step's sums at `sigma`, at the E-step of `at`.
    fn hit_mass(
        &mut self,
        py: Python<'_>,
        at: PyRef<'_, Params>,
        sigma: f64,
    ) -> PyResult<Vec<f64>> {
        let (p, n, inner) = (at.inner, self.inner.readings(), &mut self.inner);
        Ok(pair_values(run_long(py, n, || inner.hit_mass(&p, sigma))?))
    }

    /// The lambda score's sums at `l`, at the E-step of `at`.
    fn lambda_sums(&mut self, py: Python<'_>, at: PyRef<'_, Params>, l: f64) -> PyResult<Vec<f64>> {
        let (p, n, inner) = (at.inner, self.inner.readings(), &mut self.inner);
        Ok(pair_values(run_long(py, n, || inner.lambda(&p, l))?))
    }

    /// The sigma law's sums at (`sigma`, `slope`), at the E-step of `at`.
    fn hit_law(
        &mut self,
        py: Python<'_>,
        at: PyRef<'_, Params>,
        sigma: f64,
        slope: f64,
    ) -> PyResult<Vec<f64>> {
        let (p, n, inner) = (at.inner, self.inner.readings(), &mut self.inner);
        Ok(pair_values(run_long(py, n, || {
            inner.hit_law(&p, (sigma, slope))
        })?))
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyType>, (PyObject, PyObject, f64))> {
        let (z, z_exp) = self.inner.data();
        let z = z.to_vec().into_pyarray(py).into_any().unbind();
        let z_exp = z_exp.to_vec().into_pyarray(py).into_any().unbind();
        Ok((py.get_type::<EmChunk>(), (z, z_exp, self.inner.max_range())))
    }
}

/// A pass's sums as numbers, each (hi, lo).
fn pair_values<const N: usize>(s: PassSum<N>) -> Vec<f64> {
    s.iter().flat_map(|v| <[f64; 2]>::from(v.parts())).collect()
}

/// A failure of a Python source: the core's, or the source's own exception.
enum SourceError {
    Core(Error),
    Python(PyErr),
}

impl From<Error> for SourceError {
    fn from(e: Error) -> Self {
        SourceError::Core(e)
    }
}

impl From<PyErr> for SourceError {
    fn from(e: PyErr) -> Self {
        SourceError::Python(e)
    }
}

/// A Python object whose methods `expectation(params)`, `hit_mass(params, sigma)`,
/// `lambda_sums(params, l)` and `hit_law(params, sigma, slope)` return the sums of its chunks, one sequence of numbers a chunk in
/// [`EmChunk`]'s layout; they are added here, in the order given.
struct PySource<'py> {
    source: Bound<'py, PyAny>,
    readings: usize,
}

impl<'py> PySource<'py> {
    /// The chunks' sums of `method` called with `args`.
    fn chunks<const N: usize>(
        &self,
        method: &str,
        args: Bound<'py, PyTuple>,
    ) -> Result<Vec<[f64; N]>, SourceError> {
        let out = self.source.call_method1(method, args)?;
        let mut sums = Vec::new();
        for chunk in out.try_iter()? {
            let values: Vec<f64> = chunk?.extract()?;
            let values: [f64; N] = values.try_into().map_err(|v: Vec<f64>| {
                let text = format!(
                    "{method}: a chunk's sums had {} numbers; expected {N}",
                    v.len()
                );
                SourceError::Core(Error::invalid("source", text))
            })?;
            sums.push(values);
        }
        Ok(sums)
    }

    /// The chunks' pass sums of `method` called with `args` (`M` = 2 `N` numbers a chunk).
    fn pass<const N: usize, const M: usize>(
        &self,
        method: &str,
        args: Bound<'py, PyTuple>,
    ) -> Result<PassSum<N>, SourceError> {
        let sums = self.chunks::<M>(method, args)?;
        let pass = |v: [f64; M]| -> PassSum<N> {
            std::array::from_fn(|k| Sum2::from_parts(v[2 * k], v[2 * k + 1]))
        };
        Ok(sums
            .into_iter()
            .map(pass)
            .fold([Sum2::default(); N], em::add_sums))
    }

    fn pairs(&self, method: &str, at: &BeamParams, x: f64) -> Result<PairSum, SourceError> {
        let args = (Params { inner: *at }, x).into_pyobject(self.source.py())?;
        self.pass::<2, 4>(method, args)
    }
}

impl Sums for PySource<'_> {
    type Error = SourceError;

    fn readings(&self) -> usize {
        self.readings
    }

    fn expectation(&mut self, p: &BeamParams) -> Result<Totals, SourceError> {
        let args = (Params { inner: *p },).into_pyobject(self.source.py())?;
        let sums = self.chunks::<{ Totals::LEN }>("expectation", args)?;
        Ok(sums
            .into_iter()
            .map(Totals::from_array)
            .fold(Totals::default(), Totals::add))
    }

    fn hit_mass(&mut self, at: &BeamParams, sigma: f64) -> Result<PairSum, SourceError> {
        self.pairs("hit_mass", at, sigma)
    }

    fn lambda(&mut self, at: &BeamParams, l: f64) -> Result<PairSum, SourceError> {
        self.pairs("lambda_sums", at, l)
    }

    fn hit_law(&mut self, at: &BeamParams, law: (f64, f64)) -> Result<LawSum, SourceError> {
        let args = (Params { inner: *at }, law.0, law.1).into_pyobject(self.source.py())?;
        self.pass::<6, 12>("hit_law", args)
    }
}

/// The beam EM of [`beam_em`] over a Python source of `readings` readings' sums (see
/// [`PySource`]), run on this thread: the source waits for its workers, and its exceptions
/// (Ctrl-C's among them) are what the call raises.
#[pyfunction]
pub fn beam_em_with<'py>(
    py: Python<'py>,
    source: Bound<'py, PyAny>,
    readings: usize,
    start: PyRef<'py, Params>,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> PyResult<(Params, usize, bool, Vec<f64>)> {
    let mut source = PySource { source, readings };
    let fit = em::fit_with(
        &mut source,
        start.inner,
        max_iterations,
        tolerance,
        accelerate,
    );
    match fit {
        Ok(fit) => Ok(fit_values(fit)),
        Err(SourceError::Core(e)) => Err(to_py_err(py, Ok(e))),
        Err(SourceError::Python(e)) => Err(e),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<EmChunk>()?;
    m.add_function(wrap_pyfunction!(beam_em, m)?)?;
    m.add_function(wrap_pyfunction!(beam_em_pooled, m)?)?;
    m.add_function(wrap_pyfunction!(beam_em_with, m)?)?;
    m.add("BEAM_LAMBDA_RANGE", em::LAMBDA_RANGE)?;
    m.add("BEAM_EM_BLOCK", em::BLOCK)?;
    m.add("BEAM_SLOPE_FLOOR", em::SLOPE_FLOOR)?;
    Ok(())
}
