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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(py_lyap, m)?)?;
    m.add_function(wrap_pyfunction!(py_lyap_residual, m)?)?;
    Ok(())
}
