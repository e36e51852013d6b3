//! The only file that knows about Python: argument conversion, GIL release, error mapping.

use crate::error::{Error, ErrorKind};
use faer::{Mat, MatRef};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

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

// ───────────────────────────── finite elements (helper "fem") ─────────────────────────────

fn fem_nodes(nodes: &PyReadonlyArray2<'_, f64>) -> Vec<Vec<f64>> {
    let v = nodes.as_array();
    v.rows().into_iter().map(|r| r.to_vec()).collect()
}

fn fem_pairs(name: &str, p: &PyReadonlyArray2<'_, i64>) -> PyResult<Vec<(usize, usize)>> {
    let v = p.as_array();
    if v.ncols() != 2 && v.nrows() > 0 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (k, 2), found ({}, {})",
            v.nrows(),
            v.ncols()
        )));
    }
    let mut out = Vec::with_capacity(v.nrows());
    for (r, row) in v.rows().into_iter().enumerate() {
        if row[0] < 0 || row[1] < 0 {
            return Err(PyValueError::new_err(format!(
                "{name}: row {r} has a negative index ({}, {})",
                row[0], row[1]
            )));
        }
        out.push((row[0] as usize, row[1] as usize));
    }
    Ok(out)
}

/// Pack a model into a dict of numpy arrays.
fn fem_to_dict<'py>(py: Python<'py>, m: crate::fem::Model) -> PyResult<Bound<'py, PyDict>> {
    use crate::fem::{Prop, TermKind};
    let d = PyDict::new(py);
    d.set_item("M", to_numpy(py, m.m.as_ref()))?;
    d.set_item("K", to_numpy(py, m.k.as_ref()))?;
    let dofs = numpy::ndarray::Array2::from_shape_fn((m.dofs.len(), 2), |(i, j)| {
        (if j == 0 { m.dofs[i].0 } else { m.dofs[i].1 }) as i64
    });
    d.set_item("dofs", dofs.to_pyarray(py))?;
    let nq = m.dofs.len();
    let nt = m.terms.len();
    let mut a = numpy::ndarray::Array2::<f64>::zeros((nq, nt));
    for (t, term) in m.terms.iter().enumerate() {
        for &(i, v) in &term.entries {
            a[[i, t]] = v;
        }
    }
    d.set_item("term_vectors", a.to_pyarray(py))?;
    let member: Vec<i64> = m.terms.iter().map(|t| t.member as i64).collect();
    let kind: Vec<i64> = m
        .terms
        .iter()
        .map(|t| i64::from(t.kind == TermKind::Mass))
        .collect();
    let prop: Vec<i64> = m
        .terms
        .iter()
        .map(|t| i64::from(t.prop == Prop::Inertia))
        .collect();
    let weight: Vec<f64> = m.terms.iter().map(|t| t.weight).collect();
    d.set_item("term_member", member.to_pyarray(py))?;
    d.set_item("term_is_mass", kind.to_pyarray(py))?;
    d.set_item("term_is_inertia", prop.to_pyarray(py))?;
    d.set_item("term_weight", weight.to_pyarray(py))?;
    d.set_item("lengths", m.lengths.to_pyarray(py))?;
    Ok(d)
}

/// fem_truss(nodes, members, E, rho, A, fixed, consistent) -> dict (see python/pamix/fem.py).
#[pyfunction]
#[pyo3(name = "fem_truss")]
#[allow(clippy::too_many_arguments)]
fn py_fem_truss<'py>(
    py: Python<'py>,
    nodes: PyReadonlyArray2<'py, f64>,
    members: PyReadonlyArray2<'py, i64>,
    e: PyReadonlyArray1<'py, f64>,
    rho: PyReadonlyArray1<'py, f64>,
    a: PyReadonlyArray1<'py, f64>,
    fixed: PyReadonlyArray2<'py, i64>,
    consistent: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let nodes = fem_nodes(&nodes);
    let members = fem_pairs("members", &members)?;
    let fixed = fem_pairs("fixed", &fixed)?;
    let (e, rho, a) = (
        e.as_array().to_vec(),
        rho.as_array().to_vec(),
        a.as_array().to_vec(),
    );
    let mass = if consistent {
        crate::fem::MassKind::Consistent
    } else {
        crate::fem::MassKind::Lumped
    };
    let m = py
        .allow_threads(|| crate::fem::truss::truss(&nodes, &members, &e, &rho, &a, &fixed, mass))
        .map_err(|err| to_py(py, err))?;
    fem_to_dict(py, m)
}

/// fem_frame2d(nodes, members, E, rho, A, I, fixed) -> dict (see python/pamix/fem.py).
#[pyfunction]
#[pyo3(name = "fem_frame2d")]
#[allow(clippy::too_many_arguments)]
fn py_fem_frame2d<'py>(
    py: Python<'py>,
    nodes: PyReadonlyArray2<'py, f64>,
    members: PyReadonlyArray2<'py, i64>,
    e: PyReadonlyArray1<'py, f64>,
    rho: PyReadonlyArray1<'py, f64>,
    a: PyReadonlyArray1<'py, f64>,
    inertia: PyReadonlyArray1<'py, f64>,
    fixed: PyReadonlyArray2<'py, i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let nodes = fem_nodes(&nodes);
    let members = fem_pairs("members", &members)?;
    let fixed = fem_pairs("fixed", &fixed)?;
    let (e, rho, a, i) = (
        e.as_array().to_vec(),
        rho.as_array().to_vec(),
        a.as_array().to_vec(),
        inertia.as_array().to_vec(),
    );
    let m = py
        .allow_threads(|| crate::fem::frame::frame2d(&nodes, &members, &e, &rho, &a, &i, &fixed))
        .map_err(|err| to_py(py, err))?;
    fem_to_dict(py, m)
}

// ───────────────────────────── control: Riccati (helper "fem") ─────────────────────────────

/// care(A, B, Q, R, K0, tol, max_iter) -> (P, K, iterations, residual, step); Newton–Kleinman.
#[pyfunction]
#[pyo3(name = "care", signature = (a, b, q, r, k0, tol, max_iter))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn py_care<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    k0: Option<PyReadonlyArray2<'py, f64>>,
    tol: f64,
    max_iter: usize,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    usize,
    f64,
    f64,
)> {
    let a = to_mat("A", &a)?;
    let b = to_mat("B", &b)?;
    let q = to_mat("Q", &q)?;
    let r = to_mat("R", &r)?;
    let k0 = match k0 {
        Some(k) => Some(to_mat("K0", &k)?),
        None => None,
    };
    let s = py
        .allow_threads(|| {
            crate::riccati::care(
                a.as_ref(),
                b.as_ref(),
                q.as_ref(),
                r.as_ref(),
                k0.as_ref().map(|k| k.as_ref()),
                tol,
                max_iter,
            )
        })
        .map_err(|e| to_py(py, e))?;
    Ok((
        to_numpy(py, s.p.as_ref()),
        to_numpy(py, s.k.as_ref()),
        s.iterations,
        s.residual,
        s.step,
    ))
}

/// lyap_balanced(A, Q) -> X: Lyapunov after diagonal balancing of A (structural models).
#[pyfunction]
#[pyo3(name = "lyap_balanced")]
fn py_lyap_balanced<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = to_mat("A", &a)?;
    let q = to_mat("Q", &q)?;
    let x = py
        .allow_threads(|| crate::riccati::lyap_balanced(a.as_ref(), q.as_ref()))
        .map_err(|e| to_py(py, e))?;
    Ok(to_numpy(py, x.as_ref()))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(py_lyap, m)?)?;
    m.add_function(wrap_pyfunction!(py_lyap_residual, m)?)?;
    // finite elements
    m.add_function(wrap_pyfunction!(py_fem_truss, m)?)?;
    m.add_function(wrap_pyfunction!(py_fem_frame2d, m)?)?;
    // control
    m.add_function(wrap_pyfunction!(py_care, m)?)?;
    m.add_function(wrap_pyfunction!(py_lyap_balanced, m)?)?;
    Ok(())
}
