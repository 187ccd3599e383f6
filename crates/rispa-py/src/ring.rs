//! `rispa.Ring`: the model of a ring of SPAs, its matrices, static map and LQR.

use nalgebra::{DMatrix, DVector};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;

use pyo3::types::{PyDict, PyString, PyTuple};
use rispa_core::control::{bryson_weights, LqrDesign};
use rispa_core::geometry;
use rispa_core::model::{RingModel, StateSpace};
use rispa_core::units::{kpa_to_pa, m_to_mm, mm_to_m, pa_to_kpa};

use crate::convert::{self, float_array, matrix_to_numpy, type_name, vector_to_numpy, FloatArray};
use crate::errors::{guarded, input, Result};
use crate::params;
use crate::riccati::{care_result, Solved};
use rispa_core::generate::RingSpec;
use rispa_mcap::Attachment;
use rispa_ops::inputs::ParamsInput;

/// A ring of soft pneumatic actuators (SPAs) and its linear model.
///
/// Parameters
/// ----------
/// spas : int, optional
///     Number of SPAs (at least 1). Default: the count of ``params`` when it
///     fixes one, else 5 (the paper's ring).
/// params : dict, str, os.PathLike or Ring, optional
///     Overrides of the documented defaults: a dict shaped like the TOML
///     parameter file (``ring``, ``spa``, ``spa_override``, ``valve``,
///     ``controller``, ``fabrication_spread``; every value SI), a complete
///     parameter dict as :attr:`params` returns it, a path to a TOML file, or
///     another ``Ring``.
/// seed : int, optional
///     Seed of the fabrication spread (used only when ``fabrication_spread``
///     is set). Default 0.
///
/// Raises
/// ------
/// InvalidInputError
///     ``spas`` below 1, or a parameter that is not finite or not physical
///     (the message names it, e.g. ``spa[0].mass_kg``).
/// MissingFileError
///     A parameter file that does not exist.
///
/// Notes
/// -----
/// The state is ``x = [q_1..q_n, dq_1..dq_n]`` (m, m/s): the radial inward
/// displacement of each tip and its velocity; the input ``u`` is the gauge
/// pressure of each SPA (Pa); the output ``y = q`` (m). All matrices are SI.
///
/// Examples
/// --------
/// >>> import rispa
/// >>> ring = rispa.Ring()
/// >>> ring.A.shape, ring.B.shape
/// ((10, 10), (10, 5))
#[pyclass(module = "rispa._rispa", name = "Ring", frozen)]
#[derive(Debug, Clone)]
pub struct Ring {
    pub model: RingModel,
    /// The parameter input to attach to files written from this ring.
    pub attachment: Option<Attachment>,
    pub seed: u64,
}

impl Ring {
    /// One matrix of the ring's state space (A, B, C or D) as a numpy array.
    fn matrix<'py>(
        &self,
        py: Python<'py>,
        pick: impl Fn(&StateSpace) -> &DMatrix<f64>,
    ) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, pick(self.model.state_space()))
    }

    /// Builds a ring from the Python arguments (see the class docs); `implied`
    /// is the SPA count another argument implies (one occlusion per SPA).
    pub fn from_args(
        spas: Option<&Bound<'_, PyAny>>,
        implied: Option<usize>,
        params: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> Result<Ring> {
        let (spec, attachment) = ring_spec(spas, params, seed)?;
        let model = guarded(|| Ok(RingModel::new(spec.build(implied)?)?))?;
        Ok(Ring {
            model,
            attachment,
            seed: spec.seed,
        })
    }

    fn n(&self) -> usize {
        self.model.n_spas()
    }

    fn lumen_radius_m(&self) -> f64 {
        self.model.params().geometry.lumen_radius_m
    }

    /// Rows of `values` (scalar, (n,) or (k, n)), each with n entries, and
    /// whether the input was 2-D.
    fn per_spa_rows(
        &self,
        name: &str,
        values: FloatArray,
    ) -> Result<(Vec<Vec<f64>>, Option<usize>)> {
        let n = self.n();
        values.ensure_finite(name)?;
        match values.shape.as_slice() {
            [] => Ok((vec![vec![values.data[0]; n]], None)),
            [len] if *len == n => Ok((vec![values.data], None)),
            [rows, cols] if *cols == n => {
                let rows_count = *rows;
                Ok((values.rows(), Some(rows_count)))
            }
            _ => Err(input(format!(
                "{name}: expected a number, an array of shape ({n},) or (k, {n}) for the ring's {n} SPAs, got shape {}",
                values.shape_text()
            ))),
        }
    }

    fn rows_out<'py>(
        &self,
        py: Python<'py>,
        rows: Vec<Vec<f64>>,
        two_d: Option<usize>,
    ) -> Bound<'py, PyAny> {
        let n = self.n();
        match two_d {
            None => vector_to_numpy(py, rows.into_iter().next().unwrap_or_default()).into_any(),
            Some(k) => Array2::from_shape_fn((k, n), |(r, c)| rows[r][c])
                .into_pyarray(py)
                .into_any(),
        }
    }
}

/// The ring the `spas`, `params` and `seed` arguments describe, and the
/// parameter input to attach to files.
pub fn ring_spec(
    spas: Option<&Bound<'_, PyAny>>,
    params: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> Result<(RingSpec, Option<Attachment>)> {
    let spas = spas_arg(spas)?;
    let seed = match seed {
        Some(seed) if !seed.is_none() => convert::seed(seed)?,
        _ => rispa_core::defaults::SEED,
    };
    let (source, attachment) = params_input(params)?.resolve()?;
    Ok((
        RingSpec {
            spas,
            params: source,
            seed,
        },
        attachment,
    ))
}

/// Converts the `params` argument: None, a dict of overrides (the TOML
/// file's shape: `ring`, `spa`, `spa_override`, `valve`, `controller`,
/// `fabrication_spread`), a complete parameter dict (as `Ring.params`
/// returns it), a path to a TOML file, or a `Ring`.
pub fn params_input(params: Option<&Bound<'_, PyAny>>) -> Result<ParamsInput> {
    let Some(params) = params.filter(|p| !p.is_none()) else {
        return Ok(ParamsInput::Defaults);
    };
    if let Ok(ring) = params.downcast::<Ring>() {
        let ring = ring.get();
        return Ok(ParamsInput::Full(
            ring.model.params().clone(),
            ring.attachment.clone(),
        ));
    }
    if let Ok(dict) = params.downcast::<PyDict>() {
        let value = params::to_toml("params", dict.as_any())?
            .unwrap_or(toml::Value::Table(Default::default()));
        let attachment = Attachment::json("params.json", &value)?;
        return Ok(if dict.contains("geometry")? || dict.contains("spas")? {
            ParamsInput::Full(params::from_toml("params", value)?, Some(attachment))
        } else {
            ParamsInput::Overrides(params::from_toml("params", value)?, attachment)
        });
    }
    if params.is_instance_of::<PyString>() || params.hasattr("__fspath__")? {
        let path: PathBuf = params.extract()?;
        return Ok(ParamsInput::File(path));
    }
    Err(input(format!(
        "params: expected None, a dict, a path to a TOML file or a Ring, got {}",
        type_name(params)
    )))
}

/// The `spas` argument: None or an integer of at least 1.
pub fn spas_arg(spas: Option<&Bound<'_, PyAny>>) -> Result<Option<usize>> {
    match spas {
        Some(spas) if !spas.is_none() => Ok(Some(convert::count("spas", spas, 1, "SPA")?)),
        _ => Ok(None),
    }
}

#[pymethods]
impl Ring {
    #[new]
    #[pyo3(
        signature = (spas=None, params=None, seed=None),
        text_signature = "(spas=None, params=None, seed=0)"
    )]
    fn py_new(
        spas: Option<&Bound<'_, PyAny>>,
        params: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> Result<Self> {
        Ring::from_args(spas, None, params, seed)
    }

    /// State matrix A (2n × 2n; 1/s² in the lower-left block, 1/s in the lower-right).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.matrix(py, |ss| &ss.a)
    }

    /// Input matrix B (2n × n; m/(s²·Pa)).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.matrix(py, |ss| &ss.b)
    }

    /// Output matrix C (n × 2n): y = q (m).
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.matrix(py, |ss| &ss.c)
    }

    /// Feed-through matrix D (n × n, zero).
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.matrix(py, |ss| &ss.d)
    }

    /// The constant drift w of dx/dt = Ax + Bu + w (m/s, m/s²) that the rest displacement adds.
    #[getter]
    fn drift<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_numpy(py, self.model.drift().iter().copied().collect())
    }

    /// Number of states (2n).
    #[getter]
    fn nstates(&self) -> usize {
        self.model.state_space().nstates()
    }

    /// Number of inputs (n pressures).
    #[getter]
    fn ninputs(&self) -> usize {
        self.model.state_space().ninputs()
    }

    /// Number of outputs (n displacements).
    #[getter]
    fn noutputs(&self) -> usize {
        self.model.state_space().noutputs()
    }

    /// Number of SPAs n.
    #[getter]
    fn n_spas(&self) -> usize {
        self.n()
    }

    /// Every parameter of the ring as a dict (SI units).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        params::to_python(py, self.model.params())
    }

    /// Relaxed lumen radius R0 (mm).
    #[getter]
    fn lumen_radius_mm(&self) -> f64 {
        m_to_mm(self.lumen_radius_m())
    }

    /// Effective tip width of a bellows (mm).
    #[getter]
    fn tip_width_mm(&self) -> f64 {
        m_to_mm(self.model.params().tip_width_m)
    }

    /// Valve range (lowest, highest) gauge pressure (kPa).
    #[getter]
    fn pressure_range_kpa(&self) -> (f64, f64) {
        let p = self.model.params();
        (pa_to_kpa(p.pressure_min_pa), pa_to_kpa(p.pressure_max_pa))
    }

    /// Angle of each SPA in the fixed frame (rad); SPA 0 on +X by default.
    #[getter]
    fn spa_angles_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_numpy(py, self.model.params().geometry.spa_angles_rad())
    }

    /// Static occlusion ratio under constant pressures.
    ///
    /// Parameters
    /// ----------
    /// pressure_kpa : float or array_like
    ///     Gauge pressure (kPa): one value for every SPA, shape (n,), or (k, n)
    ///     for k pressure sets.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray
    ///     Occlusion ratio q/R0 per SPA, shape (n,) or (k, n). Not clipped:
    ///     above 1 means the tip would pass the centre.
    #[pyo3(signature = (pressure_kpa))]
    fn static_occlusion<'py>(
        &self,
        py: Python<'py>,
        pressure_kpa: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyAny>> {
        let (rows, two_d) =
            self.per_spa_rows("pressure_kpa", float_array("pressure_kpa", pressure_kpa)?)?;
        let n = self.n();
        let r0 = self.lumen_radius_m();
        let out = guarded(|| {
            rows.iter()
                .map(|row| {
                    let p = DVector::from_iterator(n, row.iter().map(|&v| kpa_to_pa(v)));
                    let q = self.model.static_displacement_m(&p)?;
                    Ok(q.iter().map(|&q| q / r0).collect())
                })
                .collect::<Result<Vec<Vec<f64>>>>()
        })?;
        Ok(self.rows_out(py, out, two_d))
    }

    /// Gauge pressure that holds the ring at rest at an occlusion.
    ///
    /// Parameters
    /// ----------
    /// occlusion : float or array_like
    ///     Occlusion ratio in 0..1: one value for every SPA, shape (n,) or (k, n).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray
    ///     Pressure (kPa) per SPA, shape (n,) or (k, n). It may lie outside the
    ///     valve range (see :attr:`pressure_range_kpa`).
    #[pyo3(signature = (occlusion))]
    fn hold_pressure_kpa<'py>(
        &self,
        py: Python<'py>,
        occlusion: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyAny>> {
        let (rows, two_d) =
            self.per_spa_rows("occlusion", occlusion_array("occlusion", occlusion)?)?;
        let n = self.n();
        let geometry = &self.model.params().geometry;
        for row in &rows {
            for &o in row {
                convert::check_occlusion("occlusion", o)?;
            }
        }
        let out = guarded(|| {
            Ok(rows
                .iter()
                .map(|row| {
                    let q =
                        DVector::from_iterator(n, row.iter().map(|&o| geometry.displacement_m(o)));
                    self.model
                        .hold_pressure_pa(&q)
                        .iter()
                        .map(|&p| pa_to_kpa(p))
                        .collect()
                })
                .collect())
        })?;
        Ok(self.rows_out(py, out, two_d))
    }

    /// Occlusion range each SPA can hold at rest inside the valve range.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray
    ///     Shape (n, 2): lowest and highest holdable occlusion ratio per SPA.
    fn holdable_occlusion_range<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArray2<f64>>> {
        let range = guarded(|| Ok(self.model.holdable_occlusion_range()))?;
        Ok(Array2::from_shape_fn((range.len(), 2), |(i, j)| {
            if j == 0 {
                range[i].0
            } else {
                range[i].1
            }
        })
        .into_pyarray(py))
    }

    /// Area occlusion 1 - A/A0 of the lumen polygon through the tips.
    ///
    /// Parameters
    /// ----------
    /// occlusion : float or array_like
    ///     Radial occlusion ratio per SPA: one value, shape (n,) or (k, n).
    ///
    /// Returns
    /// -------
    /// float or numpy.ndarray
    ///     The area metric (a float, or shape (k,)); NaN for fewer than 3 SPAs.
    fn area_occlusion<'py>(
        &self,
        py: Python<'py>,
        occlusion: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyAny>> {
        let (rows, two_d) =
            self.per_spa_rows("occlusion", occlusion_array("occlusion", occlusion)?)?;
        let geometry = &self.model.params().geometry;
        let values: Vec<f64> = guarded(|| {
            Ok(rows
                .iter()
                .map(|row| {
                    let q: Vec<f64> = row.iter().map(|&o| geometry.displacement_m(o)).collect();
                    geometry.area_occlusion(&q).unwrap_or(f64::NAN)
                })
                .collect())
        })?;
        Ok(match two_d {
            None => pyo3::types::PyFloat::new(py, values.first().copied().unwrap_or(f64::NAN))
                .into_any(),
            Some(_) => Array1::from_vec(values).into_pyarray(py).into_any(),
        })
    }

    /// The LQR weights (Q, R) of the ring's controller parameters (Bryson's rule).
    ///
    /// Returns
    /// -------
    /// Q : numpy.ndarray
    ///     State weight, shape (2n, 2n) (1/m², s²/m²).
    /// R : numpy.ndarray
    ///     Input weight, shape (n, n) (1/Pa²).
    fn weights<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyTuple>> {
        let (q, r) = bryson_weights(self.n(), &self.model.params().weights);
        Ok(PyTuple::new(
            py,
            [matrix_to_numpy(py, &q), matrix_to_numpy(py, &r)],
        )?)
    }

    /// The LQR of the ring with its own weights (see :meth:`weights`).
    ///
    /// Returns
    /// -------
    /// K : numpy.ndarray
    ///     Gain, shape (n, 2n) (Pa/m, Pa·s/m); the control law is u = -K x.
    /// S : numpy.ndarray
    ///     Stabilizing solution of the Riccati equation, shape (2n, 2n).
    /// E : numpy.ndarray
    ///     Closed-loop eigenvalues of A - B K (1/s), complex, shape (2n,).
    ///
    /// Raises
    /// ------
    /// SolverError
    ///     When the Riccati equation has no stabilizing solution.
    fn lqr<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyTuple>> {
        let model = &self.model;
        let design = py.detach(|| guarded(|| Ok(LqrDesign::new(model)?)))?;
        let solved = Solved {
            x: design.x_dense(),
            gain: design.gain.to_dense(),
            eigenvalues: design.closed_loop_poles.clone(),
        };
        let (x, l, g) = care_result(py, &solved);
        Ok(PyTuple::new(py, [g, x, l])?)
    }

    /// How many SPAs of this ring's tip width fit side by side at an occlusion.
    ///
    /// Parameters
    /// ----------
    /// occlusion : float or str
    ///     Occlusion ratio in 0..1 (or text such as ``"80%"``).
    /// tip_width_mm : float, optional
    ///     Effective tip width (mm); default the ring's own.
    ///
    /// Returns
    /// -------
    /// int
    #[pyo3(signature = (occlusion, tip_width_mm=None))]
    fn max_spas_that_fit(
        &self,
        occlusion: &Bound<'_, PyAny>,
        tip_width_mm: Option<&Bound<'_, PyAny>>,
    ) -> Result<usize> {
        let tip_width_mm = convert::optional_number("tip_width_mm", tip_width_mm)?
            .unwrap_or_else(|| m_to_mm(self.model.params().tip_width_m));
        fit(
            self.lumen_radius_m(),
            convert::occlusion("occlusion", occlusion)?,
            tip_width_mm,
        )
    }

    fn __repr__(&self) -> String {
        let (low, high) = self.pressure_range_kpa();
        format!(
            "Ring(spas={}, lumen_radius_mm={}, pressure_range_kpa=({low}, {high}))",
            self.n(),
            self.lumen_radius_mm()
        )
    }
}

/// An occlusion argument as an array: numbers, or text such as "80%".
fn occlusion_array(name: &str, obj: &Bound<'_, PyAny>) -> Result<FloatArray> {
    if obj.is_instance_of::<pyo3::types::PyString>() {
        let value = convert::occlusion(name, obj)?;
        return Ok(FloatArray {
            shape: Vec::new(),
            data: vec![value],
        });
    }
    float_array(name, obj)
}

fn fit(lumen_radius_m: f64, occlusion: f64, tip_width_mm: f64) -> Result<usize> {
    if !tip_width_mm.is_finite() || tip_width_mm <= 0.0 {
        return Err(input(format!(
            "tip_width_mm = {tip_width_mm} is not allowed: a positive width (mm)"
        )));
    }
    Ok(geometry::max_spas_that_fit(
        lumen_radius_m,
        occlusion,
        mm_to_m(tip_width_mm),
    )?)
}

/// How many SPAs fit side by side at an occlusion.
///
/// At occlusion ε the tips lie on a circle of diameter Dc = 2 R0 (1 - ε);
/// each tip is a chord of width w, so n_max = floor(pi / asin(w / Dc)).
///
/// Parameters
/// ----------
/// occlusion : float or str
///     Occlusion ratio in 0..1 (or text such as ``"80%"``).
/// tip_width_mm : float, optional
///     Effective tip width of a bellows (mm). Default 5.8, which makes five
///     SPAs the most that fit at 80 %, as the paper found.
/// lumen_radius_mm : float, optional
///     Relaxed lumen radius R0 (mm). Default 25.
///
/// Returns
/// -------
/// int
///
/// Raises
/// ------
/// InvalidInputError
///     An occlusion outside 0..1 or a length that is not positive.
///
/// Examples
/// --------
/// >>> import rispa
/// >>> rispa.max_spas_that_fit(0.8, tip_width_mm=5.8)
/// 5
#[pyfunction]
#[pyo3(
    signature = (occlusion, tip_width_mm=None, lumen_radius_mm=None),
    text_signature = "(occlusion, tip_width_mm=5.8, lumen_radius_mm=25.0)"
)]
pub fn max_spas_that_fit(
    occlusion: &Bound<'_, PyAny>,
    tip_width_mm: Option<&Bound<'_, PyAny>>,
    lumen_radius_mm: Option<&Bound<'_, PyAny>>,
) -> Result<usize> {
    let occlusion = convert::occlusion("occlusion", occlusion)?;
    let tip_width_mm = convert::optional_number("tip_width_mm", tip_width_mm)?
        .unwrap_or(m_to_mm(rispa_core::defaults::TIP_WIDTH_M));
    let lumen_radius_mm = convert::optional_number("lumen_radius_mm", lumen_radius_mm)?
        .unwrap_or(m_to_mm(rispa_core::defaults::LUMEN_RADIUS_M));
    if lumen_radius_mm <= 0.0 {
        return Err(input(format!(
            "lumen_radius_mm = {lumen_radius_mm} is not allowed: a positive radius (mm)"
        )));
    }
    fit(mm_to_m(lumen_radius_mm), occlusion, tip_width_mm)
}
