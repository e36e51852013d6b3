//! The only file that knows about Python: argument conversion, GIL release, error mapping.

use crate::error::{Error, ErrorKind};
use faer::{Mat, MatRef};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Map a core error to the matching class of `pamix.errors` (or KeyboardInterrupt /
/// MemoryError).
fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let cls = match e.kind {
        ErrorKind::Interrupted => return pyo3::exceptions::PyKeyboardInterrupt::new_err(e.msg),
        ErrorKind::Memory => return pyo3::exceptions::PyMemoryError::new_err(e.msg),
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

/// Run a long solve on a worker thread, the GIL released, and poll for signals every 50 ms:
/// on Ctrl-C the solve's cancellation token is set ([`crate::guard`]) and
/// `KeyboardInterrupt` is raised at once (the worker stops at its next check and its result
/// is discarded).
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    f: impl FnOnce() -> crate::Result<T> + Send + 'static,
) -> PyResult<T> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, mpsc};
    let token = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let tok = token.clone();
    std::thread::Builder::new()
        .name("pamix-solve".into())
        .spawn(move || {
            let out = crate::guard::with_token(tok, f);
            let _ = tx.send(out);
        })
        .map_err(|e| {
            pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start a solver thread: {e}"))
        })?;
    let mut rx = rx;
    loop {
        let (got, back) = py.allow_threads(move || {
            let got = rx.recv_timeout(std::time::Duration::from_millis(50));
            (got, rx)
        });
        rx = back;
        match got {
            Ok(out) => return out.map_err(|e| to_py(py, e)),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals() {
                    token.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(to_py(
                    py,
                    Error::numerical(
                        "the solver thread stopped without an answer (a panic: please report it)",
                    ),
                ));
            }
        }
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
    let arr = numpy::ndarray::Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]);
    arr.to_pyarray(py)
}

/// The quality and timings of a Lyapunov solve, read through getters or as a read-only
/// mapping (`info["digits"]`, `keys()`, `items()`, `dict(info)`).
#[pyclass(name = "LyapInfo", module = "pamix._core", frozen, mapping)]
struct PyLyapInfo {
    info: crate::lyapunov::LyapInfo,
}

impl PyLyapInfo {
    /// The keys, in the order of `keys()`.
    const KEYS: [&'static str; 15] = [
        "residual",
        "condition_lower_bound",
        "condition",
        "digits",
        "separation",
        "spectral_radius",
        "balanced_norm",
        "refined",
        "correction",
        "max_re_eig",
        "t_schur",
        "t_transform",
        "t_solve",
        "t_back",
        "t_residual",
    ];

    fn item(&self, py: Python<'_>, key: &str) -> PyResult<Option<PyObject>> {
        let i = &self.info;
        let v = match key {
            "residual" => i.residual,
            "condition_lower_bound" => i.cond_lower,
            "condition" => i.condition,
            "digits" => i.digits(),
            "separation" => i.separation,
            "spectral_radius" => i.spectral_radius,
            "balanced_norm" => i.balanced_norm,
            "refined" => {
                return Ok(Some(
                    pyo3::types::PyBool::new(py, i.refined)
                        .to_owned()
                        .into_any()
                        .unbind(),
                ));
            }
            "correction" => i.correction,
            "max_re_eig" => i.max_re_eig,
            "t_schur" => i.t_schur,
            "t_transform" => i.t_transform,
            "t_solve" => i.t_solve,
            "t_back" => i.t_back,
            "t_residual" => i.t_residual,
            _ => return Ok(None),
        };
        Ok(Some(v.into_pyobject(py)?.into_any().unbind()))
    }
}

#[pymethods]
impl PyLyapInfo {
    /// ‖ÂX̂ + X̂Âᵀ + Q̂‖_F / (2‖Â‖_F‖X̂‖_F + ‖Q̂‖_F) of X (balanced frame).
    #[getter]
    fn residual(&self) -> f64 {
        self.info.residual
    }
    /// Significant digits of X that rounding leaves.
    #[getter]
    fn digits(&self) -> f64 {
        self.info.digits()
    }
    /// The spectral condition estimate 2ρ / sep_λ.
    #[getter]
    fn condition(&self) -> f64 {
        self.info.condition
    }
    /// min |λi + λj| over the eigenvalues of A.
    #[getter]
    fn separation(&self) -> f64 {
        self.info.separation
    }
    /// Whether a refinement step was taken.
    #[getter]
    fn refined(&self) -> bool {
        self.info.refined
    }
    /// Largest real part of the eigenvalues of A.
    #[getter]
    fn max_re_eig(&self) -> f64 {
        self.info.max_re_eig
    }
    fn __getitem__(&self, py: Python<'_>, key: &str) -> PyResult<PyObject> {
        self.item(py, key)?
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(key.to_owned()))
    }
    fn __len__(&self) -> usize {
        Self::KEYS.len()
    }
    fn __contains__(&self, key: &str) -> bool {
        Self::KEYS.contains(&key)
    }
    fn __iter__(&self, py: Python<'_>) -> PyResult<PyObject> {
        Ok(Self::KEYS
            .to_vec()
            .into_pyobject(py)?
            .call_method0("__iter__")?
            .unbind())
    }
    /// The keys.
    fn keys(&self) -> Vec<&'static str> {
        Self::KEYS.to_vec()
    }
    /// (key, value) pairs.
    fn items(&self, py: Python<'_>) -> PyResult<Vec<(&'static str, PyObject)>> {
        Self::KEYS
            .iter()
            .map(|k| Ok((*k, self.__getitem__(py, k)?)))
            .collect()
    }
    /// The values.
    fn values(&self, py: Python<'_>) -> PyResult<Vec<PyObject>> {
        Self::KEYS.iter().map(|k| self.__getitem__(py, k)).collect()
    }
    /// `info[key]`, or `default` when there is no such key.
    #[pyo3(signature = (key, default=None))]
    fn get(&self, py: Python<'_>, key: &str, default: Option<PyObject>) -> PyResult<PyObject> {
        Ok(self
            .item(py, key)?
            .unwrap_or_else(|| default.unwrap_or_else(|| py.None())))
    }
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let parts: PyResult<Vec<String>> = Self::KEYS
            .iter()
            .map(|k| {
                Ok(format!(
                    "'{k}': {}",
                    self.__getitem__(py, k)?.bind(py).repr()?
                ))
            })
            .collect();
        Ok(format!("LyapInfo({{{}}})", parts?.join(", ")))
    }
}

/// X, or (X, info) with the solve's quality and timings.
fn lyap_output(
    py: Python<'_>,
    x: &Mat<f64>,
    info: &crate::lyapunov::LyapInfo,
    full_output: bool,
) -> PyResult<PyObject> {
    let xa = to_numpy(py, x.as_ref());
    if !full_output {
        return Ok(xa.into_any().unbind());
    }
    let d = PyLyapInfo { info: *info };
    Ok((xa, d).into_pyobject(py)?.into_any().unbind())
}

/// lyap(A, Q, full_output=False, refine=None) -> X, or (X, info).
#[pyfunction]
#[pyo3(name = "lyap", signature = (a, q, full_output=false, refine=None))]
fn py_lyap<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    full_output: bool,
    refine: Option<bool>,
) -> PyResult<PyObject> {
    let a = to_mat("A", &a)?;
    let q = to_mat("Q", &q)?;
    let opts = crate::lyapunov::LyapOptions {
        refine,
        ..Default::default()
    };
    let (x, info) = interruptible(py, move || {
        crate::lyapunov::lyap_with(a.as_ref(), q.as_ref(), &opts)
    })?;
    lyap_output(py, &x, &info, full_output)
}

/// LyapunovSolver(A): the real Schur form of A once; solve(Q) for every right-hand side.
#[pyclass(name = "LyapunovSolver", module = "pamix._core", frozen)]
struct PyLyapSolver {
    inner: std::sync::Arc<crate::lyapunov::LyapSolver>,
}

#[pymethods]
impl PyLyapSolver {
    #[new]
    fn new(py: Python<'_>, a: PyReadonlyArray2<'_, f64>) -> PyResult<Self> {
        let a = to_mat("A", &a)?;
        let s = interruptible(py, move || {
            crate::lyapunov::LyapSolver::new(a.as_ref(), &crate::lyapunov::LyapOptions::default())
        })?;
        Ok(Self {
            inner: std::sync::Arc::new(s),
        })
    }

    /// The order n of A.
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    /// Largest real part of the eigenvalues of A (from its Schur form).
    #[getter]
    fn max_re_eig(&self) -> f64 {
        self.inner.max_re_eig()
    }

    /// solve(Q, full_output=False) -> X solving A X + X Aᵀ + Q = 0, or (X, info).
    #[pyo3(signature = (q, full_output=false))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
        full_output: bool,
    ) -> PyResult<PyObject> {
        let q = to_mat("Q", &q)?;
        let inner = self.inner.clone();
        let (x, info) = interruptible(py, move || {
            inner.solve(q.as_ref(), &crate::lyapunov::LyapOptions::default())
        })?;
        lyap_output(py, &x, &info, full_output)
    }
}

/// schur(A) -> (T, Z, info): pamix's real Schur form A = Z T Zᵀ, with its phase times.
#[pyfunction]
#[pyo3(name = "schur")]
fn py_schur<'py>(py: Python<'py>, a: PyReadonlyArray2<'py, f64>) -> PyResult<PyObject> {
    let a = to_mat("A", &a)?;
    let (s, times) = interruptible(py, move || {
        let n = crate::check::square("A", a.as_ref())?;
        crate::check::finite("A", a.as_ref())?;
        crate::guard::require("schur", crate::guard::lyap_bytes(n))?;
        crate::schur::real_schur_timed(a.as_ref(), crate::lyapunov::default_parallelism())
    })?;
    let d = PyDict::new(py);
    d.set_item("t_hessenberg", times.hessenberg)?;
    d.set_item("t_qr", times.qr)?;
    let t = to_numpy(py, s.t.as_ref());
    let z = to_numpy(py, s.z.as_ref());
    Ok((t, z, d).into_pyobject(py)?.into_any().unbind())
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

// ---------------------------------------------------------------------------------------
// redesign: the paper's method over elementary terms
// ---------------------------------------------------------------------------------------

fn to_vec(name: &str, a: &numpy::PyReadonlyArray1<'_, f64>, allow_inf: bool) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().cloned().collect();
    for (i, x) in v.iter().enumerate() {
        if x.is_nan() || (!allow_inf && !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{name}: entry {i} is not finite ({x})"
            )));
        }
    }
    Ok(v)
}

fn vec_to_numpy<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, numpy::PyArray1<f64>> {
    numpy::PyArray1::from_slice(py, v)
}

/// The names the redesign accepts, stated once in the core: `REDESIGN_METHODS`,
/// `REDESIGN_OPTIONS`, `SUBSPACE_STRATEGIES`, `PRODUCTS_STRATEGIES`, `STATUSES`.
fn redesign_names(m: &Bound<'_, PyModule>) -> PyResult<()> {
    use crate::redesign::{Method, Options, Products, Status, Strategy};
    m.add("REDESIGN_METHODS", Method::ALL.map(Method::name).to_vec())?;
    m.add("REDESIGN_OPTIONS", Options::NAMES.to_vec())?;
    m.add(
        "SUBSPACE_STRATEGIES",
        Strategy::ALL.map(Strategy::name).to_vec(),
    )?;
    m.add(
        "PRODUCTS_STRATEGIES",
        Products::ALL.map(Products::name).to_vec(),
    )?;
    m.add("STATUSES", Status::ALL.map(Status::name).to_vec())?;
    Ok(())
}

/// The defaults of the redesign options (defined once, in Rust).
#[pyfunction]
fn redesign_defaults(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    let o = crate::redesign::Options::default();
    let d = pyo3::types::PyDict::new(py);
    d.set_item("method", o.method.name())?;
    d.set_item("rank_tol", o.rank_tol)?;
    d.set_item("max_iter", o.max_iter)?;
    d.set_item("alpha", o.alpha)?;
    d.set_item("eps", o.eps)?;
    d.set_item("printed", o.printed)?;
    d.set_item("rho0", o.rho0)?;
    d.set_item("rho_max", o.rho_max)?;
    d.set_item("check_stability", o.check_stability)?;
    d.set_item("subspace", o.subspace.name())?;
    d.set_item("products", o.products.name())?;
    d.set_item("check_tol", o.check_tol)?;
    d.set_item("accept_failed", o.accept_failed)?;
    d.set_item("dispatch_terms", crate::redesign::DISPATCH_TERMS)?;
    Ok(d)
}

/// A dynamic controller's (Ac, Bc, Cc) from Python (Dc is the gain `g`).
type ControllerArrays<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
);

/// The owned (Ac, Bc, Cc) of a dynamic controller.
type ControllerMats = (Mat<f64>, Mat<f64>, Mat<f64>);

fn controller_mats(c: Option<&ControllerArrays<'_>>) -> PyResult<Option<ControllerMats>> {
    c.map(|(a, b, cc)| {
        Ok((
            to_mat("controller A (Ac)", a)?,
            to_mat("controller B (Bc)", b)?,
            to_mat("controller C (Cc)", cc)?,
        ))
    })
    .transpose()
}

fn controller_ref(c: &ControllerMats) -> crate::structure::Controller<'_> {
    crate::structure::Controller {
        a: c.0.as_ref(),
        b: c.1.as_ref(),
        c: c.2.as_ref(),
    }
}

/// How a redesign ended (the core's `Status`); `value` is its name. `pamix.Status` is the
/// Python enum of the same names.
#[pyclass(name = "Status", module = "pamix._core", eq, eq_int, frozen)]
#[derive(Clone, Copy, PartialEq, Eq)]
enum PyStatus {
    Optimal,
    NotConverged,
    FailedCheck,
    Degenerate,
}

impl PyStatus {
    fn of(s: crate::redesign::Status) -> Self {
        use crate::redesign::Status as S;
        match s {
            S::Optimal => PyStatus::Optimal,
            S::NotConverged => PyStatus::NotConverged,
            S::FailedCheck => PyStatus::FailedCheck,
            S::Degenerate => PyStatus::Degenerate,
        }
    }
    fn core(self) -> crate::redesign::Status {
        use crate::redesign::Status as S;
        match self {
            PyStatus::Optimal => S::Optimal,
            PyStatus::NotConverged => S::NotConverged,
            PyStatus::FailedCheck => S::FailedCheck,
            PyStatus::Degenerate => S::Degenerate,
        }
    }
}

#[pymethods]
impl PyStatus {
    /// The status's name ("optimal", "not converged", "failed check", "degenerate").
    #[getter]
    fn value(&self) -> &'static str {
        self.core().name()
    }
    fn __str__(&self) -> &'static str {
        self.core().name()
    }
}

/// The outcome of the redesign pipeline, read through getters (the arrays are numpy arrays
/// made once; `FIELDS` names every getter). `pamix.RedesignResult` wraps it.
#[pyclass(name = "RedesignOutput", module = "pamix._core", frozen)]
struct PyRedesignOutput {
    out: crate::redesign::Outcome,
    law_iterations: usize,
    ga: Py<PyArray2<f64>>,
    cc: Option<Py<PyArray2<f64>>>,
    x: Py<PyArray2<f64>>,
    basis: Py<PyArray2<f64>>,
    p: Option<Py<PyArray2<f64>>>,
    ete: Option<Py<PyArray2<f64>>>,
}

impl PyRedesignOutput {
    /// Keep the small parts of `out`; the matrices move into numpy arrays (one copy each,
    /// the core's freed).
    fn new(py: Python<'_>, mut out: crate::redesign::Outcome, law_iterations: usize) -> Self {
        let take = |m: &mut Mat<f64>| -> Py<PyArray2<f64>> {
            let a = to_numpy(py, m.as_ref()).unbind();
            *m = Mat::new();
            a
        };
        let ga = take(&mut out.ga);
        let cc = out.cc.take().map(|mut m| take(&mut m));
        let x = take(&mut out.x);
        let basis = take(&mut out.basis);
        let p = out.p.take().map(|mut m| take(&mut m));
        let ete = out.ete.take().map(|mut m| take(&mut m));
        PyRedesignOutput {
            out,
            law_iterations,
            ga,
            cc,
            x,
            basis,
            p,
            ete,
        }
    }
}

#[pymethods]
impl PyRedesignOutput {
    /// The names of the getters (the keys of a result file's record).
    #[classattr]
    #[pyo3(name = "FIELDS")]
    fn fields() -> Vec<&'static str> {
        vec![
            "law_iterations",
            "method",
            "status",
            "g",
            "w",
            "U0",
            "U",
            "U_qp",
            "Ga",
            "Cc",
            "ctrl_scale",
            "lyapunov",
            "lyap_condition",
            "lyap_digits",
            "iterations",
            "converged",
            "message",
            "history",
            "null_dim",
            "largest_null",
            "smallest_kept",
            "rank_tol",
            "rank_gap",
            "subspace",
            "subspace_iterations",
            "products",
            "basis",
            "movable",
            "kkt",
            "checks",
            "closed_loop_residual",
            "mass_min_eig",
            "degenerate",
            "degenerate_reason",
            "X",
            "P",
            "q",
            "EtE",
            "scales",
            "timings",
        ]
    }
    /// QP solves of the exact section law (0: the linear law, one solve).
    #[getter]
    fn law_iterations(&self) -> usize {
        self.law_iterations
    }
    #[getter]
    fn method(&self) -> &'static str {
        self.out.method.name()
    }
    /// How the redesign ended.
    #[getter]
    fn status(&self) -> PyStatus {
        PyStatus::of(self.out.status)
    }
    /// The change of the design variables.
    #[getter]
    fn g<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        vec_to_numpy(py, &self.out.g)
    }
    /// The change of the terms, w = T g.
    #[getter]
    fn w<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        vec_to_numpy(py, &self.out.w)
    }
    #[getter(U0)]
    fn u0(&self) -> f64 {
        self.out.u0
    }
    #[getter(U)]
    fn u(&self) -> f64 {
        self.out.u
    }
    #[getter(U_qp)]
    fn u_qp(&self) -> f64 {
        self.out.u_qp
    }
    #[getter(Ga)]
    fn ga<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.ga.bind(py).clone()
    }
    /// The redesigned controller's output matrix Cc' (None for a static gain).
    #[getter(Cc)]
    fn cc<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.cc.as_ref().map(|a| a.bind(py).clone())
    }
    /// The frame's scales of the controller states (empty for a static gain).
    #[getter]
    fn ctrl_scale<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        vec_to_numpy(py, &self.out.scales.ctrl)
    }
    /// How the ideal loop's X was found ("general", "observer form" or "reused").
    #[getter]
    fn lyapunov(&self) -> &'static str {
        self.out.lyapunov
    }
    /// The ideal loop's Lyapunov condition estimate (None unless the general solve ran).
    #[getter]
    fn lyap_condition(&self) -> Option<f64> {
        self.out.lyap_condition
    }
    /// The significant digits that estimate leaves in X (None unless the general solve ran).
    #[getter]
    fn lyap_digits(&self) -> Option<f64> {
        self.out.lyap_condition.map(crate::lyapunov::digits_of)
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.out.iterations
    }
    #[getter]
    fn converged(&self) -> bool {
        self.out.converged
    }
    #[getter]
    fn message(&self) -> &str {
        &self.out.message
    }
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        vec_to_numpy(py, &self.out.history)
    }
    #[getter]
    fn null_dim(&self) -> usize {
        self.out.subspace.dim
    }
    #[getter]
    fn largest_null(&self) -> f64 {
        self.out.subspace.largest_null
    }
    #[getter]
    fn smallest_kept(&self) -> f64 {
        self.out.subspace.smallest_kept
    }
    #[getter]
    fn rank_tol(&self) -> f64 {
        self.out.subspace.rank_tol
    }
    #[getter]
    fn rank_gap(&self) -> f64 {
        self.out.subspace.gap()
    }
    #[getter]
    fn subspace(&self) -> &'static str {
        self.out.subspace.strategy
    }
    #[getter]
    fn subspace_iterations(&self) -> usize {
        self.out.subspace.iterations
    }
    #[getter]
    fn products(&self) -> &'static str {
        self.out.products
    }
    #[getter]
    fn basis<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.basis.bind(py).clone()
    }
    #[getter]
    fn movable(&self) -> Vec<bool> {
        self.out.movable.clone()
    }
    /// The KKT certificate (residuals and the multipliers of the bounds).
    #[getter]
    fn kkt<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let k = &self.out.kkt;
        let d = PyDict::new(py);
        d.set_item("stationarity", k.stationarity)?;
        d.set_item("bound_violation", k.bound_violation)?;
        d.set_item("equality", k.equality)?;
        d.set_item("complementarity", k.complementarity)?;
        d.set_item("min_multiplier", k.min_multiplier)?;
        d.set_item("lambda_lower", vec_to_numpy(py, &k.lambda_lower))?;
        d.set_item("lambda_upper", vec_to_numpy(py, &k.lambda_upper))?;
        d.set_item(
            "lambda_constraint_lower",
            vec_to_numpy(py, &k.lambda_constraint_lower),
        )?;
        d.set_item(
            "lambda_constraint_upper",
            vec_to_numpy(py, &k.lambda_constraint_upper),
        )?;
        d.set_item("constraint_violation", k.constraint_violation)?;
        Ok(d)
    }
    /// The self-check the core ran.
    #[getter]
    fn checks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.out.checks;
        let d = PyDict::new(py);
        d.set_item("closed_loop_residual", c.closed_loop_residual)?;
        d.set_item("power_mismatch", c.power_mismatch)?;
        d.set_item("bound_violation", c.bound_violation)?;
        d.set_item("mass_min_pivot", c.mass_min_pivot)?;
        d.set_item("tol", c.tol)?;
        d.set_item("passed", c.passed)?;
        d.set_item("failures", c.failures.clone())?;
        Ok(d)
    }
    #[getter]
    fn closed_loop_residual(&self) -> f64 {
        self.out.checks.closed_loop_residual
    }
    #[getter]
    fn mass_min_eig(&self) -> f64 {
        self.out.checks.mass_min_pivot
    }
    #[getter]
    fn degenerate(&self) -> bool {
        self.out.degenerate
    }
    #[getter]
    fn degenerate_reason(&self) -> &str {
        &self.out.degenerate_reason
    }
    /// The ideal loop's state correlation X.
    #[getter(X)]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.x.bind(py).clone()
    }
    /// P over the design variables (explicit products only).
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.p.as_ref().map(|a| a.bind(py).clone())
    }
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.out.q.as_ref().map(|v| vec_to_numpy(py, v))
    }
    /// EᵀE over the design variables (dense subspace only).
    #[getter(EtE)]
    fn ete<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.ete.as_ref().map(|a| a.bind(py).clone())
    }
    /// The nondimensional frame: coordinate scales, ω, variable scales.
    #[getter]
    fn scales<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let sc = &self.out.scales;
        let d = PyDict::new(py);
        d.set_item("coord", vec_to_numpy(py, &sc.coord))?;
        d.set_item("omega", sc.omega)?;
        d.set_item("var", vec_to_numpy(py, &sc.var))?;
        Ok(d)
    }
    /// Seconds per phase, in execution order.
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, secs) in &self.out.timings {
            d.set_item(*name, *secs)?;
        }
        Ok(d)
    }
}

/// The design constraints lower ≤ A g ≤ upper from the binding's arrays (all or none).
fn redesign_constraints(
    a: Option<PyReadonlyArray2<'_, f64>>,
    lower: Option<numpy::PyReadonlyArray1<'_, f64>>,
    upper: Option<numpy::PyReadonlyArray1<'_, f64>>,
    names: Option<Vec<String>>,
    n_vars: usize,
) -> PyResult<crate::redesign::Linear> {
    match (a, lower, upper, names) {
        (None, None, None, None) => Ok(crate::redesign::Linear::none(n_vars)),
        (Some(a), Some(lo), Some(hi), Some(names)) => {
            let av = a.as_array();
            let (r, c) = av.dim();
            Ok(crate::redesign::Linear {
                a: Mat::from_fn(r, c, |i, j| av[[i, j]]),
                lower: lo.as_array().to_vec(),
                upper: hi.as_array().to_vec(),
                names,
            })
        }
        _ => Err(PyValueError::new_err(
            "constraints: give all of con_a, con_lower, con_upper, con_names or none",
        )),
    }
}

/// redesign_terms(...) -> RedesignOutput. See python/pamix/redesign.py for the documented API.
#[pyfunction]
#[pyo3(signature = (m, d, k, b, h, g, n_q, terms_ptr, terms_idx, terms_val, kinds, t_rows, t_cols, t_vals, n_vars, identity,
    s, lower, upper, r=None, x0=None, names=None, method="exact", rank_tol=None, max_iter=None,
    alpha=None, eps=None, printed=None, rho0=None, rho_max=None, check_stability=None,
    subspace=None, products=None, check_tol=None, accept_failed=None,
    law_member=None, law_power=None, law_w0=None, law_x0=None, law_vars=None, law_max_iter=30, x_ideal=None,
    controller=None, con_a=None, con_lower=None, con_upper=None, con_names=None))]
#[allow(clippy::too_many_arguments)]
fn redesign_terms<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<'py, f64>,
    d: PyReadonlyArray2<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    h: Option<PyReadonlyArray2<'py, f64>>,
    g: PyReadonlyArray2<'py, f64>,
    n_q: usize,
    terms_ptr: numpy::PyReadonlyArray1<'py, i64>,
    terms_idx: numpy::PyReadonlyArray1<'py, i64>,
    terms_val: numpy::PyReadonlyArray1<'py, f64>,
    kinds: numpy::PyReadonlyArray1<'py, i64>,
    t_rows: numpy::PyReadonlyArray1<'py, i64>,
    t_cols: numpy::PyReadonlyArray1<'py, i64>,
    t_vals: numpy::PyReadonlyArray1<'py, f64>,
    n_vars: usize,
    identity: bool,
    s: numpy::PyReadonlyArray1<'py, f64>,
    lower: numpy::PyReadonlyArray1<'py, f64>,
    upper: numpy::PyReadonlyArray1<'py, f64>,
    r: Option<PyReadonlyArray2<'py, f64>>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
    names: Option<Vec<String>>,
    method: &str,
    rank_tol: Option<f64>,
    max_iter: Option<usize>,
    alpha: Option<f64>,
    eps: Option<f64>,
    printed: Option<bool>,
    rho0: Option<f64>,
    rho_max: Option<f64>,
    check_stability: Option<bool>,
    subspace: Option<&str>,
    products: Option<&str>,
    check_tol: Option<f64>,
    accept_failed: Option<bool>,
    law_member: Option<numpy::PyReadonlyArray1<'py, i64>>,
    law_power: Option<numpy::PyReadonlyArray1<'py, f64>>,
    law_w0: Option<numpy::PyReadonlyArray1<'py, f64>>,
    law_x0: Option<numpy::PyReadonlyArray1<'py, f64>>,
    law_vars: Option<numpy::PyReadonlyArray1<'py, i64>>,
    law_max_iter: usize,
    x_ideal: Option<PyReadonlyArray2<'py, f64>>,
    controller: Option<ControllerArrays<'py>>,
    con_a: Option<PyReadonlyArray2<'py, f64>>,
    con_lower: Option<numpy::PyReadonlyArray1<'py, f64>>,
    con_upper: Option<numpy::PyReadonlyArray1<'py, f64>>,
    con_names: Option<Vec<String>>,
) -> PyResult<PyRedesignOutput> {
    use crate::assembly::Linking;
    use crate::redesign::{Method, Options, Problem, Products, Strategy};
    use crate::structure::Kind;
    let mm = to_mat("M", &m)?;
    let dd = to_mat("D", &d)?;
    let kk = to_mat("K", &k)?;
    let bb = to_mat("B", &b)?;
    // H = None: the sensors measure the full state (H = I is never formed)
    let hh = h.as_ref().map(|h| to_mat("H", h)).transpose()?;
    let gg = to_mat("G", &g)?;
    let index_of = |name: &str, a: &numpy::PyReadonlyArray1<'py, i64>| -> PyResult<Vec<usize>> {
        a.as_array()
            .iter()
            .map(|&v| {
                usize::try_from(v)
                    .map_err(|_| PyValueError::new_err(format!("{name}: negative index {v}")))
            })
            .collect()
    };
    let tt = crate::structure::Terms::from_csc(
        n_q,
        index_of("terms", &terms_ptr)?,
        index_of("terms", &terms_idx)?,
        terms_val.as_array().to_vec(),
    )
    .map_err(|e| to_py(py, e))?;
    let kinds: Vec<Kind> = kinds
        .as_array()
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            Kind::from_code(c).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "kinds: entry {i} is {c}; expected 0 (stiffness), 1 (damping) or 2 (mass)"
                ))
            })
        })
        .collect::<PyResult<_>>()?;
    let nt = tt.ncols();
    let link = if identity {
        Linking::identity(nt)
    } else {
        let rows = t_rows.as_array();
        let cols = t_cols.as_array();
        let vals = t_vals.as_array();
        if rows.len() != cols.len() || rows.len() != vals.len() {
            return Err(PyValueError::new_err("T: triplet arrays differ in length"));
        }
        let mut e = Vec::with_capacity(rows.len());
        for i in 0..rows.len() {
            if rows[i] < 0 || cols[i] < 0 {
                return Err(PyValueError::new_err("T: negative index"));
            }
            e.push((rows[i] as usize, cols[i] as usize, vals[i]));
        }
        Linking::from_triplets(nt, n_vars, e)
    };
    let s = to_vec("s", &s, false)?;
    let lower = to_vec("lower", &lower, true)?;
    let upper = to_vec("upper", &upper, true)?;
    let rr = match &r {
        Some(a) => Some(to_mat("R", a)?),
        None => None,
    };
    let xx0 = match &x0 {
        Some(a) => Some(to_mat("X0", a)?),
        None => None,
    };
    let def = Options::default();
    let opts = Options {
        method: Method::parse(method).map_err(|e| to_py(py, e))?,
        rank_tol: rank_tol.unwrap_or(def.rank_tol),
        max_iter: max_iter.unwrap_or(def.max_iter),
        alpha: alpha.unwrap_or(def.alpha),
        eps: eps.unwrap_or(def.eps),
        printed: printed.unwrap_or(def.printed),
        rho0: rho0.unwrap_or(def.rho0),
        rho_max: rho_max.unwrap_or(def.rho_max),
        check_stability: check_stability.unwrap_or(def.check_stability),
        subspace: match subspace {
            Some(x) => Strategy::parse(x).map_err(|e| to_py(py, e))?,
            None => def.subspace,
        },
        products: match products {
            Some(x) => Products::parse(x).map_err(|e| to_py(py, e))?,
            None => def.products,
        },
        check_tol: check_tol.unwrap_or(def.check_tol),
        accept_failed: accept_failed.unwrap_or(def.accept_failed),
    };
    let index = |name: &str, a: &numpy::PyReadonlyArray1<'py, i64>| -> PyResult<Vec<usize>> {
        a.as_array()
            .iter()
            .map(|&v| {
                usize::try_from(v)
                    .map_err(|_| PyValueError::new_err(format!("{name}: negative index {v}")))
            })
            .collect()
    };
    let law = match (law_member, law_power, law_w0, law_x0, law_vars) {
        (Some(m), Some(pw), Some(w0), Some(x0v), Some(v)) => {
            Some(crate::redesign::law::SectionLaw {
                member: index("law_member", &m)?,
                power: to_vec("law_power", &pw, false)?,
                w0: to_vec("law_w0", &w0, false)?,
                x0: to_vec("law_x0", &x0v, false)?,
                vars: index("law_vars", &v)?,
            })
        }
        (None, None, None, None, None) => None,
        _ => {
            return Err(PyValueError::new_err(
                "law: give all of law_member, law_power, law_w0, law_x0, law_vars or none",
            ));
        }
    };
    let known_x = x_ideal.map(|x| to_mat("reuse X", &x)).transpose()?;
    let ctrl = controller_mats(controller.as_ref())?;
    let cons = redesign_constraints(con_a, con_lower, con_upper, con_names, n_vars)?;
    let (out, law_iterations) = interruptible(py, move || {
        let known = known_x.as_ref().map(|x| x.as_ref());
        let p = Problem {
            m: mm.as_ref(),
            d: dd.as_ref(),
            k: kk.as_ref(),
            b: bb.as_ref(),
            h: hh.as_ref().map(|x| x.as_ref()),
            g: gg.as_ref(),
            terms: &tt,
            kinds,
            link,
            s,
            lower,
            upper,
            r: rr.as_ref().map(|x| x.as_ref()),
            x0: xx0.as_ref().map(|x| x.as_ref()),
            names,
            controller: ctrl.as_ref().map(controller_ref),
        };
        match &law {
            Some(l) => {
                crate::redesign::law::redesign_exact_law(&p, l, &opts, law_max_iter, known, &cons)
            }
            None => crate::redesign::redesign_constrained(&p, &opts, known, &cons).map(|o| (o, 0)),
        }
    })?;
    Ok(PyRedesignOutput::new(py, out, law_iterations))
}

/// assemble_power_qp(Ahat, Lam, Y, R, G) -> (P, q, U0): the Hadamard assembly kernel
/// P = (ÂᵀRÂ) ∘ (Λ Y Λᵀ), q_t = (ÂᵀRG Y Λᵀ)_tt (for benchmarks and tests).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn assemble_power_qp<'py>(
    py: Python<'py>,
    ahat: PyReadonlyArray2<'py, f64>,
    lam: PyReadonlyArray2<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
    f64,
)> {
    let ahat = to_mat("Ahat", &ahat)?;
    let lam = to_mat("Lam", &lam)?;
    let y = to_mat("Y", &y)?;
    let r = to_mat("R", &r)?;
    let g = to_mat("G", &g)?;
    let (nu, nt, nz) = (ahat.nrows(), ahat.ncols(), y.nrows());
    let shapes = [
        ("Lam", lam.nrows(), lam.ncols(), nt, nz),
        ("Y", y.nrows(), y.ncols(), nz, nz),
        ("R", r.nrows(), r.ncols(), nu, nu),
        ("G", g.nrows(), g.ncols(), nu, nz),
    ];
    for (name, a, b, ea, eb) in shapes {
        if a != ea || b != eb {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({ea}, {eb}), found ({a}, {b})"
            )));
        }
    }
    let qp = py.allow_threads(|| {
        crate::assembly::power_qp(
            ahat.as_ref(),
            lam.as_ref(),
            y.as_ref(),
            r.as_ref(),
            g.as_ref(),
        )
    });
    Ok((to_numpy(py, qp.p.as_ref()), vec_to_numpy(py, &qp.q), qp.u0))
}

// ───────────────────────────── finite elements ─────────────────────────────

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
    // the term vectors as compressed sparse columns (a member touches a few DOFs)
    let mut ptr: Vec<i64> = Vec::with_capacity(m.terms.len() + 1);
    let mut idx: Vec<i64> = Vec::new();
    let mut val: Vec<f64> = Vec::new();
    ptr.push(0);
    for term in &m.terms {
        let mut e = term.entries.clone();
        e.sort_by_key(|&(i, _)| i);
        for (i, v) in e {
            if v != 0.0 {
                idx.push(i as i64);
                val.push(v);
            }
        }
        ptr.push(idx.len() as i64);
    }
    d.set_item("term_ptr", ptr.to_pyarray(py))?;
    d.set_item("term_idx", idx.to_pyarray(py))?;
    d.set_item("term_val", val.to_pyarray(py))?;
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

/// Per-member mass formulations from a flag per member (true: consistent).
fn fem_mass_kinds(consistent: &PyReadonlyArray1<'_, bool>) -> Vec<crate::fem::MassKind> {
    use crate::fem::MassKind;
    consistent
        .as_array()
        .iter()
        .map(|&c| {
            if c {
                MassKind::Consistent
            } else {
                MassKind::Lumped
            }
        })
        .collect()
}

/// fem_truss(nodes, members, E, rho, A, fixed, consistent, node_mass) -> dict (see
/// python/pamix/fem.py); `consistent` one flag per member, `node_mass` per global DOF or empty.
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
    consistent: PyReadonlyArray1<'py, bool>,
    node_mass: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let nodes = fem_nodes(&nodes);
    let members = fem_pairs("members", &members)?;
    let fixed = fem_pairs("fixed", &fixed)?;
    let (e, rho, a, nmass) = (
        e.as_array().to_vec(),
        rho.as_array().to_vec(),
        a.as_array().to_vec(),
        node_mass.as_array().to_vec(),
    );
    let mass = fem_mass_kinds(&consistent);
    let m = py
        .allow_threads(|| {
            crate::fem::truss::truss(&nodes, &members, &e, &rho, &a, &fixed, &mass, &nmass)
        })
        .map_err(|err| to_py(py, err))?;
    fem_to_dict(py, m)
}

/// fem_frame2d(nodes, members, E, rho, A, I, fixed, consistent, node_mass) -> dict (see
/// python/pamix/fem.py); `consistent` one flag per member, `node_mass` per global DOF or empty.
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
    consistent: PyReadonlyArray1<'py, bool>,
    node_mass: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let nodes = fem_nodes(&nodes);
    let members = fem_pairs("members", &members)?;
    let fixed = fem_pairs("fixed", &fixed)?;
    let (e, rho, a, i, nmass) = (
        e.as_array().to_vec(),
        rho.as_array().to_vec(),
        a.as_array().to_vec(),
        inertia.as_array().to_vec(),
        node_mass.as_array().to_vec(),
    );
    let mass = fem_mass_kinds(&consistent);
    let m = py
        .allow_threads(|| {
            crate::fem::frame::frame2d(&nodes, &members, &e, &rho, &a, &i, &fixed, &mass, &nmass)
        })
        .map_err(|err| to_py(py, err))?;
    fem_to_dict(py, m)
}

// ───────────────────────────── control: Riccati ─────────────────────────────

/// care(A, B, Q, R, K0, tol, max_iter, sign=True) -> (P, K, iterations, sign_iterations,
/// residual, step, start, certified): sign-function start (unless `sign` is false or K0
/// given), then Newton–Kleinman; `certified`: P proves A − B·K stable with the margin
/// `CERTIFICATE_MARGIN` (else the caller checks the eigenvalues).
#[pyfunction]
#[pyo3(name = "care", signature = (a, b, q, r, k0, tol, max_iter, sign=true))]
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
    sign: bool,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    usize,
    usize,
    f64,
    f64,
    String,
    bool,
)> {
    let a = to_mat("A", &a)?;
    let b = to_mat("B", &b)?;
    let q = to_mat("Q", &q)?;
    let r = to_mat("R", &r)?;
    let k0 = match k0 {
        Some(k) => Some(to_mat("K0", &k)?),
        None => None,
    };
    let s = interruptible(py, move || {
        crate::riccati::care_with(
            a.as_ref(),
            b.as_ref(),
            q.as_ref(),
            r.as_ref(),
            k0.as_ref().map(|k| k.as_ref()),
            if sign {
                crate::riccati::Start::Sign
            } else {
                crate::riccati::Start::Newton
            },
            tol,
            max_iter,
        )
    })?;
    Ok((
        to_numpy(py, s.p.as_ref()),
        to_numpy(py, s.k.as_ref()),
        s.iterations,
        s.sign_iterations,
        s.residual,
        s.step,
        s.start,
        s.certified,
    ))
}

// ───────────────────────────── analysis: robustness numerics ─────────────────────────────

/// Copy a 1-D numpy array into a Vec.
fn analysis_vec<T: numpy::Element + Copy>(a: &PyReadonlyArray1<'_, T>) -> Vec<T> {
    a.as_array().iter().copied().collect()
}

fn analysis_flags<'py>(py: Python<'py>, f: &[Vec<bool>]) -> Bound<'py, PyArray2<bool>> {
    let cols = f.first().map_or(0, |r| r.len());
    numpy::ndarray::Array2::from_shape_fn((f.len(), cols), |(i, j)| f[i][j]).to_pyarray(py)
}

/// eigenvalues(A) -> complex array: eigenvalues without vectors (balanced, the core's Schur form).
#[pyfunction]
#[pyo3(name = "eigenvalues")]
fn py_eigenvalues<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<numpy::Complex64>>> {
    let a = to_mat("A", &a)?;
    if a.nrows() != a.ncols() {
        return Err(to_py(
            py,
            Error::input(format!(
                "A: must be square, found shape ({}, {})",
                a.nrows(),
                a.ncols()
            )),
        ));
    }
    let ev = interruptible(py, move || {
        crate::analysis::eigenvalues(a.as_ref(), crate::lyapunov::default_parallelism())
    })?;
    let v: Vec<numpy::Complex64> = ev.iter().map(|z| numpy::Complex64::new(z.0, z.1)).collect();
    Ok(numpy::PyArray1::from_vec(py, v))
}

/// stability_interval(A, B, C, kappa_max) -> (lo, hi, frequencies, checks): the gain
/// interval of A + κ B C by the loop transfer (see rust/src/analysis/gain.rs).
#[pyfunction]
#[pyo3(name = "stability_interval")]
fn py_stability_interval<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    kappa_max: f64,
) -> PyResult<(f64, f64, usize, usize)> {
    let a = to_mat("A_open", &a)?;
    let b = to_mat("B", &b)?;
    let c = to_mat("C", &c)?;
    let g = interruptible(py, move || {
        crate::analysis::gain::stability_interval(
            a.as_ref(),
            b.as_ref(),
            c.as_ref(),
            kappa_max,
            crate::lyapunov::default_parallelism(),
        )
    })?;
    Ok((g.lo, g.hi, g.frequencies, g.checks))
}

/// stability_interval_w(A, W, kappa_max) -> (lo, hi, frequencies, checks): as
/// `stability_interval` with W factored by its SVD.
#[pyfunction]
#[pyo3(name = "stability_interval_w")]
fn py_stability_interval_w<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    w: PyReadonlyArray2<'py, f64>,
    kappa_max: f64,
) -> PyResult<(f64, f64, usize, usize)> {
    let a = to_mat("A_open", &a)?;
    let w = to_mat("W", &w)?;
    let g = interruptible(py, move || {
        crate::analysis::gain::stability_interval_w(
            a.as_ref(),
            w.as_ref(),
            kappa_max,
            crate::lyapunov::default_parallelism(),
        )
    })?;
    Ok((g.lo, g.hi, g.frequencies, g.checks))
}

/// element_flags(vectors, kinds, groups, M_fix, D_fix, K_fix, w, xi, errors, BGH, clip) ->
/// bool array (levels × samples): which element-error samples are unstable.
#[pyfunction]
#[pyo3(name = "element_flags")]
#[allow(clippy::too_many_arguments)]
fn py_element_flags<'py>(
    py: Python<'py>,
    vectors: PyReadonlyArray2<'py, f64>,
    kinds: PyReadonlyArray1<'py, i64>,
    groups: PyReadonlyArray1<'py, i64>,
    m_fix: PyReadonlyArray2<'py, f64>,
    d_fix: PyReadonlyArray2<'py, f64>,
    k_fix: PyReadonlyArray2<'py, f64>,
    w: PyReadonlyArray1<'py, f64>,
    xi: PyReadonlyArray2<'py, f64>,
    errors: PyReadonlyArray1<'py, f64>,
    bgh: PyReadonlyArray2<'py, f64>,
    clip: bool,
) -> PyResult<Bound<'py, PyArray2<bool>>> {
    let vectors = to_mat("vectors", &vectors)?;
    let (kinds, groups) = (analysis_vec(&kinds), analysis_vec(&groups));
    let (m_fix, d_fix, k_fix) = (
        to_mat("M_fix", &m_fix)?,
        to_mat("D_fix", &d_fix)?,
        to_mat("K_fix", &k_fix)?,
    );
    let (w, errors) = (analysis_vec(&w), analysis_vec(&errors));
    let xi = to_mat("xi", &xi)?;
    let bgh = to_mat("BGH", &bgh)?;
    let f = interruptible(py, move || {
        let el = crate::analysis::montecarlo::Elements::new(
            vectors.as_ref(),
            &kinds,
            &groups,
            m_fix.as_ref(),
            d_fix.as_ref(),
            k_fix.as_ref(),
        )?;
        crate::analysis::montecarlo::element_flags(
            &el,
            &w,
            xi.as_ref(),
            &errors,
            bgh.as_ref(),
            clip,
        )
    })?;
    Ok(analysis_flags(py, &f))
}

/// gain_flags(A_open, MB, G, H, xg, errors) -> bool array (levels × samples): which
/// gain-error samples are unstable; xg is samples × (m·p), each row Ξ_s row-major.
#[pyfunction]
#[pyo3(name = "gain_flags")]
fn py_gain_flags<'py>(
    py: Python<'py>,
    a_open: PyReadonlyArray2<'py, f64>,
    mb: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
    xg: PyReadonlyArray2<'py, f64>,
    errors: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<bool>>> {
    let a = to_mat("A_open", &a_open)?;
    let (mb, g, h) = (to_mat("MB", &mb)?, to_mat("G", &g)?, to_mat("H", &h)?);
    let xg = xg.as_array().iter().copied().collect::<Vec<f64>>();
    let errors = analysis_vec(&errors);
    let f = interruptible(py, move || {
        crate::analysis::montecarlo::gain_flags(
            a.as_ref(),
            mb.as_ref(),
            g.as_ref(),
            h.as_ref(),
            &xg,
            &errors,
        )
    })?;
    Ok(analysis_flags(py, &f))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // faer's own high-level calls (eigendecompositions, QR, SVD, operators) use its global
    // setting: the same fixed task count as the core's products (thread-count-independent bits).
    faer::set_global_parallelism(crate::lyapunov::default_parallelism());
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(py_lyap, m)?)?;
    m.add_class::<PyLyapSolver>()?;
    m.add_class::<PyLyapInfo>()?;
    m.add_function(wrap_pyfunction!(py_lyap_residual, m)?)?;
    m.add_function(wrap_pyfunction!(py_schur, m)?)?;
    // redesign
    m.add_function(wrap_pyfunction!(redesign_terms, m)?)?;
    m.add_function(wrap_pyfunction!(redesign_defaults, m)?)?;
    m.add_class::<PyRedesignOutput>()?;
    m.add_class::<PyStatus>()?;
    redesign_names(m)?;
    m.add_function(wrap_pyfunction!(assemble_power_qp, m)?)?;
    // finite elements
    m.add_function(wrap_pyfunction!(py_fem_truss, m)?)?;
    m.add_function(wrap_pyfunction!(py_fem_frame2d, m)?)?;
    // control
    m.add_function(wrap_pyfunction!(py_care, m)?)?;
    // analysis
    m.add_function(wrap_pyfunction!(py_eigenvalues, m)?)?;
    m.add_function(wrap_pyfunction!(py_stability_interval, m)?)?;
    m.add_function(wrap_pyfunction!(py_stability_interval_w, m)?)?;
    m.add_function(wrap_pyfunction!(py_element_flags, m)?)?;
    m.add_function(wrap_pyfunction!(py_gain_flags, m)?)?;
    Ok(())
}
