"""Models from OpenSees: the live OpenSeesPy domain and printModel -JSON files.

The live-domain tests build the models in OpenSeesPy (an optional test dependency: skipped,
with the reason, where it cannot be imported) and compare pamix's natural frequencies with
OpenSees's own ``eigen()``. The file test reads ``tests/data/opensees_portal.json``, written by
OpenSeesPy 3.7.1's ``printModel -JSON`` (the script is in the test below), against the eigenvalues
OpenSees printed for it, and runs without OpenSeesPy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pamix
from pamix.control import lqr, state_space
from pamix.generators import point_actuators

DATA = Path(__file__).resolve().parent / "data"
REL = 1e-8  # the acceptance tolerance on ω² against OpenSees's eigen()


def _ops() -> Any:
    try:
        import openseespy.opensees as ops
    except (ImportError, RuntimeError) as exc:  # RuntimeError: the wheel found no BLAS
        pytest.skip(f"openseespy not usable here ({exc}); pip install openseespy")
    ops.wipe()
    return ops


def _eigen(ops: Any, n: int) -> np.ndarray:
    return np.array(ops.eigen("-fullGenLapack", n))


def _redesign(model: Any, places: list[tuple[Any, int]] | None = None) -> pamix.RedesignResult:
    """An LQR loop with point forces at (node tag, direction) (default: at every free DOF),
    redesigned over the member areas."""
    D = model.damping(0.02, modes=(0, -1))
    if places is None:
        places = [(model.node_names[n], d) for n, d in model.dofs]
    B = point_actuators(model, [(model.node_index(t), d) for t, d in places])
    A, Bs = state_space(model.M, D, model.K, B)
    # scale the state weight to the model so the gain is moderate in any units
    w = model.natural_frequencies()
    Q = np.diag(np.r_[np.diag(model.K), np.diag(model.M)])
    G = -lqr(A, Bs, Q, np.eye(B.shape[1]) * float(np.max(np.diag(model.K))) / w[-1] ** 2).K
    H = np.eye(A.shape[0])
    return pamix.redesign(model, B=B, H=H, G=G, D=D, lower=0.5 * model.A, variables="area")


def _truss_2d(ops: Any) -> None:
    """A 2-D cantilever truss in N, m, kg: Truss and corotTruss, lumped and -cMass, a node
    mass, a massless bar, node tags that are not 1..n."""
    ops.model("basic", "-ndm", 2, "-ndf", 2)
    xy = {1: (0, 0), 3: (0, 1.5), 5: (2, 0), 7: (2, 1.5), 9: (4, 0), 11: (4, 1.5)}
    for t, (x, y) in xy.items():
        ops.node(t, float(x), float(y))
    ops.fix(1, 1, 1)
    ops.fix(3, 1, 1)
    ops.mass(11, 150.0, 150.0)
    ops.uniaxialMaterial("Elastic", 1, 2.0e11)
    ops.uniaxialMaterial("Elastic", 2, 7.0e10)
    bars = [(1, 5), (5, 9), (3, 7), (7, 11), (5, 7), (9, 11), (1, 7), (5, 11), (3, 5), (7, 9)]
    for k, (i, j) in enumerate(bars):
        kind = "corotTruss" if k % 3 == 2 else "Truss"
        args = [kind, 20 + k, i, j, 1e-3 * (1 + 0.1 * k), 1 + (k % 2)]
        if k != 4:  # element 24 is massless
            args += ["-rho", 7.85 * (1 + 0.1 * k)]
        if k % 4 == 1:
            args += ["-cMass", 1]
        ops.element(*args)


def test_truss_2d_from_the_live_domain(tmp_path: Path) -> None:
    ops = _ops()
    _truss_2d(ops)
    model = pamix.fem.from_opensees()
    assert isinstance(model, pamix.fem.Truss)
    lam = _eigen(ops, model.n_dofs)
    assert np.max(np.abs(model.natural_frequencies() ** 2 / lam - 1)) < REL
    # OpenSees's conventions: tags as names, -cMass per element, node mass fixed
    assert model.node_names == [1, 3, 5, 7, 9, 11] and model.node_index(11) == 5
    assert model.member_index(24) == 4
    assert model.mass[1] == "consistent" and model.mass[0] == "lumped"
    assert model.node_masses[model.node_index(11)].tolist() == [150.0, 150.0]
    assert model.E[1] == 7.0e10 and model.E[0] == 2.0e11
    # the node mass is in M, in no design term
    tr = model.terms()
    assert np.sum(tr.member == 4) == 1  # the massless bar: its stiffness term only
    Mt = tr.matrix("mass")
    k = model.dof_index(model.node_index(11), "x")
    assert abs((model.M - Mt)[k, k] - 150.0) < 1e-9 * 150.0
    # the same model from the file printModel -JSON writes (supports and -cMass given)
    js = tmp_path / "truss.json"
    ops.printModel("-JSON", "-file", str(js))
    cm = [20 + k for k in range(10) if k % 4 == 1]
    f = pamix.fem.from_opensees(js, fixed={1: [1, 1], 3: [1, 1]}, consistent=cm)
    assert np.array_equal(f.M, model.M) and np.array_equal(f.K, model.K)
    # the redesign over member areas keeps the closed loop; the node mass is not a variable
    res = _redesign(model)
    assert res.check() and res.U < res.U0 and res.feasible_dim > 0
    assert len(res.delta) == 10
    # the messages and labels name the OpenSees tags
    with pytest.warns(
        pamix.NoFeasibleChangeWarning, match="at x at node 5 "
    ):  # tag 5, the third node
        _redesign(model, [(9, 1)])


def test_truss_3d_from_the_live_domain() -> None:
    """A 3-D tower bay in mm, t, s (E in MPa): corotTruss and Truss, node masses."""
    ops = _ops()
    ops.model("basic", "-ndm", 3, "-ndf", 3)
    base = [(0, 0), (1000, 0), (1000, 1000), (0, 1000)]
    for lev in range(3):
        for k, (x, y) in enumerate(base):
            ops.node(100 * lev + k + 1, float(x), float(y), 1200.0 * lev)
    for k in range(4):
        ops.fix(k + 1, 1, 1, 1)
    for k in range(4):
        ops.mass(200 + k + 1, 0.05, 0.05, 0.02)
    ops.uniaxialMaterial("Elastic", 1, 2.1e5)
    tag = 1
    for lev in range(2):
        lo, hi = 100 * lev, 100 * (lev + 1)
        for k in range(4):
            a, b = k + 1, (k + 1) % 4 + 1
            for i, j in ((lo + a, hi + a), (hi + a, hi + b), (lo + a, hi + b), (lo + b, hi + a)):
                kind = "corotTruss" if tag % 2 else "Truss"
                ops.element(kind, tag, i, j, 400.0, 1, "-rho", 7.85e-9 * 400.0)
                tag += 1
        ops.element("Truss", tag, hi + 1, hi + 3, 300.0, 1, "-rho", 2.4e-6, "-cMass", 1)
        tag += 1
    model = pamix.fem.from_opensees()
    assert model.nodes.shape[1] == 3 and model.n_dofs == 24
    lam = _eigen(ops, model.n_dofs)
    assert np.max(np.abs(model.natural_frequencies() ** 2 / lam - 1)) < REL
    res = _redesign(model)
    assert res.check() and res.U < res.U0 and res.feasible_dim > 0


def _portal(ops: Any) -> None:
    """The two-bay portal of tests/data/opensees_portal.json (N, m, kg)."""
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for tag, x, y in [(10, 0, 0), (11, 0, 3.5), (12, 6, 3.5), (13, 6, 0), (14, 3, 3.5)]:
        ops.node(tag, float(x), float(y))
    ops.fix(10, 1, 1, 1)
    ops.fix(13, 1, 1, 1)
    ops.mass(11, 2000.0, 2000.0, 50.0)
    ops.mass(12, 2000.0, 2000.0, 50.0)
    ops.mass(14, 500.0, 500.0, 10.0)
    ops.geomTransf("Linear", 1)
    ops.geomTransf("PDelta", 2)
    ops.element("elasticBeamColumn", 101, 10, 11, 0.012, 2.0e11, 1.2e-4, 2, "-mass", 94.2)
    ops.element("elasticBeamColumn", 102, 13, 12, 0.012, 2.0e11, 1.2e-4, 2, "-mass", 94.2)
    ops.element("elasticBeamColumn", 103, 11, 14, 0.008, 2.0e11, 2.4e-4, 1, "-mass", 62.8)
    ops.element("elasticBeamColumn", 104, 14, 12, 0.008, 2.0e11, 2.4e-4, 1)


# OpenSeesPy 3.7.1, eigen("-fullGenLapack", 9) of _portal (the model of the JSON file)
PORTAL_EIGEN = [
    1942.1916184970396,
    32764.45985909506,
    243534.9677385351,
    305453.4545730774,
    319164.1962940685,
    1469087.8370884103,
    1874033.0876012002,
    2036983.1817998383,
    13169227.586609751,
]


def test_frame_from_a_printmodel_json_file() -> None:
    """No OpenSeesPy needed: the file and the eigenvalues OpenSees printed for it."""
    path = DATA / "opensees_portal.json"
    with pytest.raises(pamix.InputError, match="holds no supports"):
        pamix.fem.from_opensees(path)
    f = pamix.fem.from_opensees(path, fixed={10: [1, 1, 1], 13: [1, 1, 1]})
    assert isinstance(f, pamix.fem.Frame2D) and f.n_dofs == 9
    assert f.member_names == [101, 102, 103, 104] and f.mass == ["lumped"] * 4
    w2 = f.natural_frequencies() ** 2
    assert np.max(np.abs(w2 / np.array(PORTAL_EIGEN) - 1)) < REL
    res = _redesign(f)
    assert res.check() and res.U < res.U0 and res.feasible_dim > 0


def test_frame_from_the_live_domain_lumped_and_cmass() -> None:
    ops = _ops()
    _portal(ops)
    f = pamix.fem.from_opensees()
    lam = _eigen(ops, f.n_dofs)
    assert np.max(np.abs(f.natural_frequencies() ** 2 / lam - 1)) < REL
    assert np.max(np.abs(lam / np.array(PORTAL_EIGEN) - 1)) < 1e-12  # the fixture is this model
    # -cMass elements: consistent beam mass as OpenSees forms it
    ops.wipe()
    _portal(ops)
    ops.remove("element", 103)
    ops.element("elasticBeamColumn", 103, 11, 14, 0.008, 2.0e11, 2.4e-4, 1, "-mass", 62.8, "-cMass")
    g = pamix.fem.from_opensees()
    assert g.mass[g.member_index(103)] == "consistent"
    lam = _eigen(ops, g.n_dofs)
    assert np.max(np.abs(g.natural_frequencies() ** 2 / lam - 1)) < REL
    res = _redesign(g)
    assert res.check() and res.U < res.U0 and res.feasible_dim > 0


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (
            lambda ops: ops.element(
                "elasticTimoshenkoBeam", 7, 1, 2, 2e11, 8e10, 0.01, 8e-5, 0.008, 1
            ),
            r"element 7 \(ElasticTimoshenkoBeam2d\): pamix cannot represent this element type",
        ),
        (
            lambda ops: ops.element(
                "elasticBeamColumn", 7, 1, 2, 0.01, 2e11, 8e-5, 1, "-release", 1
            ),
            r"element 7 \(ElasticBeam2d\): moment release",
        ),
        (
            lambda ops: (
                ops.geomTransf("Linear", 2, "-jntOffset", 0.1, 0.0, 0.0, 0.0),
                ops.element("elasticBeamColumn", 7, 1, 2, 0.01, 2e11, 8e-5, 2),
            ),
            r"element 7 \(ElasticBeam2d\): its transformation 2 has rigid offsets",
        ),
        (
            lambda ops: (
                ops.uniaxialMaterial("Elastic", 1, 2e11),
                ops.element("Truss", 7, 1, 2, 1e-3, 1),
            ),
            r"element 7 \(Truss\): a truss bar in a beam-column model",
        ),
    ],
)
def test_frame_refusals_name_the_element(build: Any, match: str) -> None:
    ops = _ops()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(1, 0.0, 0.0)
    ops.node(2, 0.0, 3.0)
    ops.fix(1, 1, 1, 1)
    ops.mass(2, 1.0, 1.0, 1.0)
    ops.geomTransf("Linear", 1)
    ops.element("elasticBeamColumn", 5, 1, 2, 0.01, 2e11, 8e-5, 1)
    build(ops)
    with pytest.raises(pamix.InputError, match=match):
        pamix.fem.from_opensees()


@pytest.mark.parametrize(
    ("material", "match"),
    [
        (("Steel01", 1, 2.5e8, 2e11, 0.01), r"element 3 \(Truss\): material 1 is a Steel01"),
        (("Elastic", 1, 2e11, 0.5), r"element 3 \(Truss\): material 1 has damping eta"),
        (("Elastic", 1, 2e11, 0.0, 1e11), r"element 3 \(Truss\): material 1 has Eneg"),
    ],
)
def test_truss_material_refusals(material: tuple[Any, ...], match: str) -> None:
    ops = _ops()
    ops.model("basic", "-ndm", 2, "-ndf", 2)
    for t, x, y in ((1, 0, 0), (2, 1, 0), (3, 0, 1)):
        ops.node(t, float(x), float(y))
    ops.fix(1, 1, 1)
    ops.fix(3, 1, 1)
    ops.uniaxialMaterial(*material)
    ops.element("Truss", 3, 1, 2, 1e-3, 1, "-rho", 1.0)
    ops.element("Truss", 4, 3, 2, 1e-3, 1, "-rho", 1.0)
    with pytest.raises(pamix.InputError, match=match):
        pamix.fem.from_opensees()


def test_lumped_frame_without_rotary_mass_is_refused_with_the_tag() -> None:
    ops = _ops()
    _portal(ops)
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(10, 0.0, 0.0)
    ops.node(11, 0.0, 3.0)
    ops.fix(10, 1, 1, 1)
    ops.geomTransf("Linear", 1)
    ops.element("elasticBeamColumn", 101, 10, 11, 0.01, 2e11, 8e-5, 1, "-mass", 78.5)
    with pytest.raises(pamix.InputError, match=r"no mass at node 11 direction rz.*-cMass"):
        pamix.fem.from_opensees()


def test_json_errors_without_opensees(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"nodes": []}), encoding="utf-8")
    with pytest.raises(pamix.InputError, match="not an OpenSees printModel -JSON model"):
        pamix.fem.from_opensees(bad)
    with pytest.raises(pamix.InputError, match="cannot read"):
        pamix.fem.from_opensees(tmp_path / "missing.json")
    data = json.loads((DATA / "opensees_portal.json").read_text(encoding="utf-8"))
    data["StructuralAnalysisModel"]["geometry"]["elements"][2]["type"] = "ForceBeamColumn2d"
    other = tmp_path / "other.json"
    other.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(pamix.InputError, match=r"element 103 \(ForceBeamColumn2d\)"):
        pamix.fem.from_opensees(other, fixed=[10, 13])


def test_model_file_opensees_and_node_masses(tmp_path: Path) -> None:
    """[structure] type = "opensees" (file + supports), actuators at node tags; and
    node_masses on a frame2d model file give the same M as the JSON's node masses."""
    import shutil

    from pamix import modelfile

    shutil.copy(DATA / "opensees_portal.json", tmp_path / "portal.json")
    common = """
[damping]
type = "rayleigh"
zeta = 0.02
modes = [0, -1]
[actuators]
at = [[11, "x"], [11, "y"], [11, "rz"], [12, "x"], [12, "y"], [12, "rz"], [14, "x"],
      [14, "y"], [14, "rz"]]
[controller]
type = "lqr"
[bounds]
lower = 0.004
[redesign]
variables = "area"
"""
    text = '[structure]\ntype = "opensees"\nfile = "portal.json"\n'
    text += "supports = {10 = [1, 1, 1], 13 = [1, 1, 1]}\n"
    (tmp_path / "os.toml").write_text(text + common, encoding="utf-8")
    mf = modelfile.load_model(tmp_path / "os.toml")
    m = mf.kwargs["model"]
    assert m.node_names == [10, 11, 12, 13, 14]
    assert np.max(np.abs(m.natural_frequencies() ** 2 / np.array(PORTAL_EIGEN) - 1)) < REL
    res = mf.redesign()
    assert res.check() and res.U < res.U0
    res.save(tmp_path / "r.json", m)  # the tags and node masses travel with the result
    back = pamix.load_result(tmp_path / "r.json")._original
    assert back.node_names == m.node_names and np.array_equal(back.M, m.M)
    # the same frame written out as a frame2d file, node masses given by node index
    sam = json.loads((DATA / "opensees_portal.json").read_text(encoding="utf-8"))
    els = sam["StructuralAnalysisModel"]["geometry"]["elements"]
    tags = [10, 11, 12, 13, 14]
    mem = ", ".join(f"[{tags.index(e['nodes'][0])}, {tags.index(e['nodes'][1])}]" for e in els)
    fr = f"""[structure]
type = "frame2d"
nodes = [[0, 0], [0, 3.5], [6, 3.5], [6, 0], [3, 3.5]]
members = [{mem}]
E = 2e11
A = [{", ".join(str(e["A"]) for e in els)}]
I = [{", ".join(str(e["Iz"]) for e in els)}]
rho = [{", ".join(str(e["massperlength"] / e["A"]) for e in els)}]
mass = "lumped"
supports = [0, 3]
node_masses = [[1, 2000.0, 2000.0, 50.0], [2, 2000.0, 2000.0, 50.0], [4, 500.0, 500.0, 10.0]]
"""
    act = common.replace("[[11,", "[[1,").replace("[11,", "[1,").replace("[12,", "[2,")
    act = act.replace("[14,", "[4,")
    (tmp_path / "fr.toml").write_text(fr + act, encoding="utf-8")
    f2 = modelfile.load(tmp_path / "fr.toml")["model"]
    assert np.allclose(f2.M, m.M, rtol=1e-15, atol=0) and np.allclose(f2.K, m.K, rtol=1e-15)
    with pytest.raises(pamix.InputError, match="no supports"):
        (tmp_path / "bad.toml").write_text(
            '[structure]\ntype = "opensees"\nfile = "portal.json"\n' + common, encoding="utf-8"
        )
        modelfile.load(tmp_path / "bad.toml")
