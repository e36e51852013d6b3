//! The only file that knows about Python: argument conversion, GIL release, error mapping.

use crate::error::{Error, ErrorKind};
use faer::{Mat, MatRef};
use numpy::{PyArray2, PyReadonlyArray2, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Map a core error to the matching class of `pamix.errors`.
fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let cls = match e.kind {
        ErrorKind::Input => "InputError",
        ErrorKind::Singular => "SingularProblemError",
        ErrorKind::Infeasible => "InfeasibleError",
        ErrorKind::Convergence => "ConvergenceError",
        ErrorKind::Numerical => "NumericalError",
    };
    match py
        .import("pamix.errors")
        .and_then(|m| m.getattr(cls))
        .and_then(|c| c.call1((e.msg.clone(),)))
    {
        Ok(obj) => PyErr::from_value(obj),
        Err(_) => PyValueError::new_err(e.msg),
    }
}

/// Copy a 2-D float64 numpy array (any strides) into an owned faer matrix.
fn to_mat(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Mat<f64>> {
    let v = a.as_array();
    let (r, c) = v.dim();
    let m = Mat::from_fn(r, c, |i, j| v[[i, j]]);
    if m.as_ref().norm_l2().is_finite() {
        Ok(m)
    } else {
        Err(PyValueError::new_err(format!(
            "{name}: contains non-finite entries"
        )))
    }
}

fn to_numpy<'py>(py: Python<'py>, m: MatRef<'_, f64>) -> Bound<'py, PyArray2<f64>> {
    let arr = numpy::ndarray::Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m.read(i, j));
    arr.to_pyarray(py)
}

/// lyap(A, Q) -> X solving A X + X Aᵀ + Q = 0.
#[pyfunction]
#[pyo3(name = "lyap")]
fn py_lyap<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = to_mat("A", &a)?;
    let q = to_mat("Q", &q)?;
    let x = py
        .allow_threads(|| crate::lyapunov::lyap(a.as_ref(), q.as_ref()))
        .map_err(|e| to_py(py, e))?;
    Ok(to_numpy(py, x.as_ref()))
}

/// lyap_residual(A, X, Q) -> ‖AX+XAᵀ+Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F).
#[pyfunction]
#[pyo3(name = "lyap_residual")]
fn py_lyap_residual(
    a: PyReadonlyArray2<'_, f64>,
    x: PyReadonlyArray2<'_, f64>,
    q: PyReadonlyArray2<'_, f64>,
) -> PyResult<f64> {
    let a = to_mat("A", &a)?;
    let x = to_mat("X", &x)?;
    let q = to_mat("Q", &q)?;
    let n = a.nrows();
    for (name, m) in [("A", &a), ("X", &x), ("Q", &q)] {
        if m.nrows() != n || m.ncols() != n {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({n}, {n}), found ({}, {})",
                m.nrows(),
                m.ncols()
            )));
        }
    }
    Ok(crate::lyapunov::residual(
        a.as_ref(),
        x.as_ref(),
        q.as_ref(),
    ))
}

// ---- scale: the exact redesign at scale (helper "scale"; rust/src/scale/) ----------------

fn vec1(name: &str, a: &numpy::PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: entry {i} is not finite"
        )));
    }
    Ok(v)
}

/// scale_redesign(terms, kinds, s, lower, B, H, G, upper=None, R=None, X0=None,
/// rank_rtol=1e-10, nullspace="auto") -> dict (see rust/src/scale/mod.rs).
#[pyfunction]
#[pyo3(name = "scale_redesign", signature = (terms, kinds, s, lower, b, h, g, upper=None, r=None, x0=None, rank_rtol=1e-10, nullspace="auto"))]
#[allow(clippy::too_many_arguments)]
fn py_scale_redesign<'py>(
    py: Python<'py>,
    terms: PyReadonlyArray2<'py, f64>,
    kinds: numpy::PyReadonlyArray1<'py, i64>,
    s: numpy::PyReadonlyArray1<'py, f64>,
    lower: numpy::PyReadonlyArray1<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    upper: Option<numpy::PyReadonlyArray1<'py, f64>>,
    r: Option<PyReadonlyArray2<'py, f64>>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
    rank_rtol: f64,
    nullspace: &str,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use crate::scale;
    use pyo3::types::PyDict;
    let terms = to_mat("terms", &terms)?;
    let kinds: Vec<u8> = kinds
        .as_array()
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            u8::try_from(k)
                .ok()
                .filter(|&k| k <= 2)
                .ok_or_else(|| PyValueError::new_err(format!("kinds: entry {i} is not 0, 1 or 2")))
        })
        .collect::<PyResult<_>>()?;
    let s = vec1("s", &s)?;
    let lower = vec1("lower", &lower)?;
    let upper = upper.map(|u| vec1("upper", &u)).transpose()?;
    let b = to_mat("B", &b)?;
    let h = to_mat("H", &h)?;
    let g = to_mat("G", &g)?;
    let r = r.map(|r| to_mat("R", &r)).transpose()?;
    let x0 = x0.map(|x| to_mat("X0", &x)).transpose()?;
    let opts = scale::Options {
        rank_rtol,
        nullspace: scale::NullMethod::parse(nullspace).map_err(|e| to_py(py, e))?,
        ..Default::default()
    };
    let out = py
        .allow_threads(|| {
            let prob = scale::Problem {
                terms: terms.as_ref(),
                kinds: &kinds,
                s: &s,
                lower: &lower,
                upper: upper.as_deref(),
                b: b.as_ref(),
                h: h.as_ref(),
                g: g.as_ref(),
                r: r.as_ref().map(|m| m.as_ref()),
                x0: x0.as_ref().map(|m| m.as_ref()),
            };
            scale::solve(&prob, &opts)
        })
        .map_err(|e| to_py(py, e))?;
    let d = PyDict::new(py);
    d.set_item("g", numpy::PyArray1::from_vec(py, out.g))?;
    d.set_item("U0", out.u0)?;
    d.set_item("U", out.u)?;
    d.set_item("U_direct", out.u_direct)?;
    d.set_item("Ga", to_numpy(py, out.ga.as_ref()))?;
    d.set_item("N", to_numpy(py, out.basis.as_ref()))?;
    let n = PyDict::new(py);
    n.set_item("method", out.null.method)?;
    n.set_item("dim", out.null.dim)?;
    n.set_item("lambda_max", out.null.lambda_max)?;
    n.set_item("threshold", out.null.threshold)?;
    n.set_item("largest_null", out.null.largest_null)?;
    n.set_item("smallest_kept", out.null.smallest_kept)?;
    n.set_item("iterations", out.null.iterations)?;
    n.set_item("residual", out.null.residual)?;
    n.set_item("nnz", out.null.nnz)?;
    d.set_item("null", n)?;
    let q = PyDict::new(py);
    q.set_item("iterations", out.qp.iterations)?;
    q.set_item("active", out.qp.active)?;
    q.set_item("stationarity", out.qp.stationarity)?;
    q.set_item("primal_infeasibility", out.qp.primal_infeasibility)?;
    q.set_item("complementarity", out.qp.complementarity)?;
    q.set_item("min_multiplier", out.qp.min_multiplier)?;
    q.set_item("active_rows", out.qp.active_rows)?;
    q.set_item("multipliers", out.qp.multipliers)?;
    d.set_item("qp", q)?;
    let c = PyDict::new(py);
    c.set_item("constraint_residual", out.checks.constraint_residual)?;
    c.set_item("closed_loop_residual", out.checks.closed_loop_residual)?;
    c.set_item("power_mismatch", out.checks.power_mismatch)?;
    c.set_item("bound_violation", out.checks.bound_violation)?;
    c.set_item("mass_pd", out.checks.mass_pd)?;
    d.set_item("checks", c)?;
    let t = PyDict::new(py);
    for (name, secs) in out.timings {
        t.set_item(name, secs)?;
    }
    d.set_item("timings", t)?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(py_lyap, m)?)?;
    m.add_function(wrap_pyfunction!(py_lyap_residual, m)?)?;
    m.add_function(wrap_pyfunction!(py_scale_redesign, m)?)?;
    Ok(())
}
