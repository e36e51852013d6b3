r"""Reading OpenSees models: the live OpenSeesPy domain or a ``printModel -JSON`` file.

:func:`read_opensees` reads nodes, node masses, supports and elements into an
:class:`OpenSeesModel`, the arguments of a :class:`pamix.fem.Truss` (``Truss``,
``corotTruss``; 2-D and 3-D) or a :class:`pamix.fem.Frame2D` (``elasticBeamColumn``, 2-D);
:func:`pamix.fem.from_opensees` builds the model. OpenSees's conventions:

* an element's mass is **lumped** unless it was defined with ``-cMass`` (then consistent:
  ρL/6 [2 1; 1 2] for a bar, the cubic-Hermite matrix for a beam-column, as OpenSees forms
  them); OpenSees's mass per length m̄ becomes the density ρ = m̄/A, so under redesign an
  element's mass follows its area;
* node masses (``ops.mass``) are fixed, non-designed masses (``node_masses``);
* a truss member's E is its ``uniaxialMaterial Elastic``'s E;
* node and element tags are the model's names: ``model.node_index(tag)``,
  ``model.member_index(tag)``, and pictures and messages show the tags.

Elements, materials, transformations or constraints pamix cannot represent are refused with
a :class:`pamix.InputError` naming the element tag and type.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["read_opensees", "OpenSeesModel", "with_tags", "TRUSS_TYPES", "FRAME_TYPES"]

#: JSON element types read as truss bars
TRUSS_TYPES = ("Truss", "CorotTruss")
#: JSON element types read as plane beam-columns
FRAME_TYPES = ("ElasticBeam2d",)
_TRANSFORMS = ("LinearCrdTransf2d", "PDeltaCrdTransf2d", "CorotCrdTransf2d")
_ELASTIC = ("ElasticMaterial", "Elastic")


def _ops() -> Any:
    try:
        import openseespy.opensees as ops
    except (ImportError, RuntimeError) as exc:  # openseespy raises RuntimeError without BLAS
        raise InputError(
            "source: no file given, and OpenSeesPy cannot be imported to read the current "
            f"domain ({exc}); pass the file written by printModel('-JSON', '-file', name)"
        ) from None
    return ops


def _live_domain() -> tuple[dict[str, Any], dict[Any, list[int]], set[Any]]:
    """(printModel JSON, supports {tag: 1-based DOFs}, tags of elements with -cMass)."""
    ops = _ops()
    tags = list(ops.getEleTags())
    if not tags:
        raise InputError("source: the OpenSees domain has no elements (build the model first)")
    constrained = list(ops.getConstrainedNodes()) if hasattr(ops, "getConstrainedNodes") else []
    if constrained:
        raise InputError(
            f"source: nodes {constrained} are tied by multi-point constraints (equalDOF, "
            "rigidLink, rigidDiaphragm); pamix models supports by fix only"
        )
    with tempfile.TemporaryDirectory() as tmp:
        js = os.path.join(tmp, "model.json")
        txt = os.path.join(tmp, "model.txt")
        ops.printModel("-JSON", "-file", js)
        ops.printModel("-file", txt)  # the text form, which says which elements use -cMass
        data = json.loads(Path(js).read_text(encoding="utf-8"))
        printed = Path(txt).read_text(encoding="utf-8", errors="replace")
    fixed = {int(n): [int(d) for d in ops.getFixedDOFs(n)] for n in ops.getFixedNodes()}
    return data, fixed, _consistent_from_print(printed)


def _consistent_from_print(text: str) -> set[Any]:
    """Tags of the elements whose printout says they use consistent mass (-cMass)."""
    out: set[Any] = set()
    tag: int | None = None
    head = re.compile(r"^\s*(?:Element:\s*(\d+)|CorotTruss, tag:\s*(\d+)|ElasticBeam2d:\s*(\d+))")
    flag = re.compile(r"(?:cMass|Consistent Mass):\s*(\d+)")
    for line in text.splitlines():
        m = head.match(line)
        if m:
            tag = int(next(g for g in m.groups() if g is not None))
        f = flag.search(line)
        if f and tag is not None and int(f.group(1)) != 0:
            out.add(tag)
    return out


def _parse_fixed(fixed: Any, ndf: int) -> dict[Any, list[int]]:
    """``fixed``: {tag: OpenSees fix flags} or a sequence of tags (fully fixed)."""
    if isinstance(fixed, Mapping):
        out = {}
        for tag, flags in fixed.items():
            fl = [int(v) for v in np.atleast_1d(flags)]
            if len(fl) != ndf or any(v not in (0, 1) for v in fl):
                raise InputError(
                    f"fixed: node {tag}: expected {ndf} flags of 0/1 as in OpenSees's fix "
                    f"command, got {flags!r}"
                )
            out[_tag(tag)] = [d + 1 for d, v in enumerate(fl) if v]
        return out
    return {_tag(t): list(range(1, ndf + 1)) for t in fixed}


def _tag(t: Any) -> Any:
    try:
        return int(t)
    except (TypeError, ValueError):
        return t


def _refuse(el: dict[str, Any], why: str) -> InputError:
    return InputError(f"element {el.get('name')} ({el.get('type')}): {why}")


@dataclass
class OpenSeesModel:
    """An OpenSees model as the arguments of :class:`pamix.fem.Truss` (``kind == "truss"``)
    or :class:`pamix.fem.Frame2D` (``kind == "frame2d"``): 0-based nodes and members in the
    model's order, ``fixed`` as (node, direction) pairs, one mass formulation per member,
    node masses per DOF (or None), and the OpenSees tags as names."""

    kind: str
    nodes: list[list[float]]
    members: list[tuple[int, int]]
    E: list[float]
    rho: list[float]
    A: list[float]
    I: list[float]  # noqa: E741
    fixed: list[tuple[int, int]]
    mass: list[str]
    node_masses: np.ndarray | None
    node_tags: list[Any]
    member_tags: list[Any]


def read_opensees(
    source: str | os.PathLike[str] | None = None,
    *,
    fixed: Any = None,
    consistent: Any = None,
) -> OpenSeesModel:
    """The current OpenSeesPy domain (``source`` None) or a ``printModel -JSON`` file as an
    :class:`OpenSeesModel`; the arguments are those of :func:`pamix.fem.from_opensees`,
    which documents them.

    Raises
    ------
    pamix.InputError
        What pamix cannot represent, naming the element tag and type.
    """
    if source is None:
        data, live_fixed, live_cmass = _live_domain()
        where = "the OpenSees domain"
    else:
        path = Path(source)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputError(f"source: cannot read {str(path)!r} ({exc.strerror})") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"source: {str(path)!r} is not JSON ({exc})") from None
        live_fixed, live_cmass = None, set()
        where = repr(str(path))
    return _build(data, where, live_fixed, live_cmass, fixed, consistent)


def _build(
    data: Any,
    where: str,
    live_fixed: dict[Any, list[int]] | None,
    live_cmass: set[Any],
    fixed: Any,
    consistent: Any,
) -> OpenSeesModel:
    try:
        sam = data["StructuralAnalysisModel"]
        nodes_js = sam["geometry"]["nodes"]
        elems = sam["geometry"]["elements"]
        props = sam.get("properties", {})
    except (KeyError, TypeError):
        raise InputError(
            f"source: {where} is not an OpenSees printModel -JSON model "
            "(no StructuralAnalysisModel.geometry.nodes/elements)"
        ) from None
    if not elems:
        raise InputError(f"source: {where} has no elements")
    mats = {str(m["name"]): m for m in props.get("uniaxialMaterials", [])}
    transfs = {str(t["name"]): t for t in props.get("crdTransformations", [])}
    tags = [_tag(n["name"]) for n in nodes_js]
    index = {t: k for k, t in enumerate(tags)}
    coords = [list(map(float, n["crd"])) for n in nodes_js]
    ndm = len(coords[0])
    kinds = {e.get("type") for e in elems}
    is_frame = bool(kinds & set(FRAME_TYPES))
    for el in elems:
        ty = el.get("type")
        if ty not in TRUSS_TYPES + FRAME_TYPES:
            raise _refuse(
                el,
                "pamix cannot represent this element type (supported: Truss, corotTruss; "
                "elasticBeamColumn in 2-D)",
            )
        if is_frame and ty in TRUSS_TYPES:
            raise _refuse(
                el, "a truss bar in a beam-column model (pamix's Frame2D has beam-columns only)"
            )
    dpn = 3 if is_frame else ndm
    if is_frame and ndm != 2:
        raise InputError("source: beam-columns are supported in 2-D models (-ndm 2 -ndf 3) only")
    for n in nodes_js:
        if int(n.get("ndf", dpn)) != dpn or len(n["crd"]) != ndm:
            raise InputError(
                f"source: node {n['name']} has {n.get('ndf')} DOFs and {len(n['crd'])} "
                f"coordinates; a {'plane frame' if is_frame else f'{ndm}-D truss'} needs "
                f"{dpn} DOFs and {ndm} coordinates per node"
            )
    cmass = live_cmass if consistent is None else {_tag(t) for t in consistent}
    members, E, A, rho, I, mass, names = [], [], [], [], [], [], []
    for el in elems:
        tag = _tag(el["name"])
        try:
            i, j = (index[_tag(t)] for t in el["nodes"])
        except (KeyError, ValueError):
            raise _refuse(
                el, f"its nodes {el.get('nodes')} are not two nodes of the model"
            ) from None
        a = float(el["A"])
        mpl = float(el.get("massperlength", 0.0))
        if not a > 0:
            raise _refuse(el, f"area A = {a} must be > 0")
        if el["type"] in TRUSS_TYPES:
            if "material" not in el:
                raise _refuse(el, "a section-based truss; pamix needs a uniaxialMaterial Elastic")
            mat = mats.get(str(el["material"]))
            E.append(_elastic_E(el, mat))
        else:
            if int(el.get("release", 0)) != 0:
                raise _refuse(el, f"moment release {el['release']} is not represented")
            tr = transfs.get(str(el.get("crdTransformation")))
            if tr is None or tr.get("type") not in _TRANSFORMS:
                raise _refuse(
                    el,
                    f"coordinate transformation {None if tr is None else tr.get('type')!r} "
                    "is not represented (Linear, PDelta, Corotational without offsets are)",
                )
            off = [k for k in tr if k not in ("name", "type")]
            if off:
                raise _refuse(el, f"its transformation {tr['name']} has rigid offsets ({off})")
            E.append(float(el["E"]))
            I.append(float(el["Iz"]))
        members.append((i, j))
        A.append(a)
        rho.append(mpl / a)
        mass.append("consistent" if tag in cmass else "lumped")
        names.append(tag)
    sup = live_fixed if fixed is None else _parse_fixed(fixed, dpn)
    if sup is None:
        raise InputError(
            f"fixed: {where} holds no supports (printModel -JSON does not write them); give "
            "them as fixed={tag: [1, 1, 0], ...} (OpenSees fix flags) or a list of fixed tags"
        )
    fx: list[tuple[int, int]] = []
    for t, dofs in sup.items():
        if t not in index:
            raise InputError(f"fixed: node {t} is not a node of the model")
        fx.extend((index[t], d - 1) for d in dofs if d <= dpn)
    nmass = np.zeros((len(tags), dpn))
    for k, n in enumerate(nodes_js):
        if "mass" in n:
            m = np.asarray(n["mass"], dtype=float)
            nmass[k, : m.size] = m[:dpn]
    return OpenSeesModel(
        kind="frame2d" if is_frame else "truss",
        nodes=coords,
        members=members,
        E=E,
        rho=rho,
        A=A,
        I=I,
        fixed=fx,
        mass=mass,
        node_masses=nmass if np.any(nmass) else None,
        node_tags=tags,
        member_tags=names,
    )


def _elastic_E(el: dict[str, Any], mat: dict[str, Any] | None) -> float:
    if mat is None:
        raise _refuse(el, f"material {el.get('material')} is not in the model's uniaxialMaterials")
    if mat.get("type") not in _ELASTIC:
        raise _refuse(
            el,
            f"material {mat.get('name')} is a {mat.get('type')}; pamix needs a linear "
            "uniaxialMaterial Elastic",
        )
    e = float(mat.get("Epos", mat.get("E", np.nan)))
    eneg = float(mat.get("Eneg", e))
    if eneg != e:
        raise _refuse(el, f"material {mat['name']} has Eneg = {eneg} != E = {e} (not linear)")
    if float(mat.get("eta", 0.0)) != 0.0:
        raise _refuse(
            el,
            f"material {mat['name']} has damping eta = {mat['eta']}; pamix takes damping as "
            "a matrix D given to the redesign",
        )
    return e


def with_tags(msg: str, node_tags: list[Any], member_tags: list[Any]) -> str:
    """Rewrite 0-based node/member indices in a model error as OpenSees tags."""

    def node(m: re.Match[str]) -> str:
        k = int(m.group(2))
        return f"{m.group(1)}{node_tags[k]}" if k < len(node_tags) else m.group(0)

    msg = re.sub(r"(nodes? )(\d+)", node, msg)
    msg = re.sub(
        r"(and )(\d+)( coincide)", lambda m: f"and {node_tags[int(m.group(2))]} coincide", msg
    )

    def member(m: re.Match[str]) -> str:
        k = int(m.group(1))
        return f"element {member_tags[k]}" if k < len(member_tags) else m.group(0)

    msg = re.sub(r"member (\d+)", member, msg)
    if msg.startswith("mass: no mass at") and "rz" in msg:
        msg += (
            "; OpenSees's lumped beam-column mass has no rotary inertia: give the node one "
            "(ops.mass(tag, mx, my, J)) or build the element with -cMass"
        )
    return f"{msg} (node and element numbers are OpenSees tags)"
