"""Kernel vector layouts generated from the blocks' dataclasses (standoff_mj.kernel_layout)."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect

import numpy as np
import pytest

from standoff_mj.jit import KERNEL_MODULES
from standoff_mj.kernel_layout import Fields, Layout, LayoutError


@dataclasses.dataclass(frozen=True)
class _Gains:
    kp: float = 2.0
    ki: float = 0.5
    on: bool = True
    mode: str = "a"
    cutoff: float = 10.0


def _layout(**kw) -> Layout:
    lay = Layout(
        "test",
        Fields("gains", _Gains, derived={"cutoff": "alpha"}, host={"mode": "Python only"}, **kw),
        "dt",
        ("inertia", 3),
    )
    lay.offsets(*lay.slots)  # every slot read, as a kernel module's constants do
    return lay


def test_offsets_follow_the_fields_then_the_plain_slots():
    lay = _layout()
    assert lay.slots == {
        "kp": (0, 1), "ki": (1, 1), "on": (2, 1), "alpha": (3, 1), "dt": (4, 1),
        "inertia": (5, 3),
    }  # fmt: skip
    assert lay.size == 8
    v = lay.pack(gains=_Gains(), alpha=0.25, dt=0.004, inertia=(1, 2, 3))
    np.testing.assert_array_equal(v, [2.0, 0.5, 1.0, 0.25, 0.004, 1, 2, 3])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(alpha=0.25, dt=0.004, inertia=(1, 2, 3)), "no value for 'gains'"),
        (dict(gains=_Gains(), dt=0.004, inertia=(1, 2, 3)), "no value for slot 'alpha'"),
        (dict(gains=_Gains(), alpha=0.2, dt=0.004, inertia=(1, 2)), "takes 3 value"),
        (dict(gains=_Gains(), alpha=0.2, dt=0.1, inertia=(1, 2, 3), x=1), r"\['x'\]"),
        (dict(gains=_Gains(), alpha=0.2, dt=0.1, inertia=(1, 2, 3), kp=1), "'kp' comes from"),
        (dict(gains=None, alpha=0.2, dt=0.1, inertia=(1, 2, 3)), "may not be None"),
        (dict(gains=object(), alpha=0.2, dt=0.1, inertia=(1, 2, 3)), "must be a _Gains"),
    ],
)
def test_pack_names_what_is_wrong(kwargs, match):
    with pytest.raises(LayoutError, match=match):
        _layout().pack(**kwargs)


def test_an_optional_part_given_none_is_zeros_with_its_extra_slots():
    lay = Layout("opt", Fields("g", _Gains, derived={"cutoff": "alpha"}, host={"mode": "-"},
                               optional=True, extra=("dt",)), "n")  # fmt: skip
    lay.offsets(*lay.slots)
    np.testing.assert_array_equal(lay.pack(g=None, n=7), [0, 0, 0, 0, 0, 7])


def test_a_field_no_kernel_reads_is_an_error_where_the_vector_is_made():
    # A field added to the parameter class lands in the layout; a kernel that took no
    # constant for it would run as if it did not exist (the silent case this guards).
    lay = Layout("new field", Fields("gains", _Gains, host={"mode": "-", "cutoff": "-"}))
    lay.offsets("kp", "ki")
    with pytest.raises(LayoutError, match=r"no kernel reads slot\(s\) \['on'\].*_Gains"):
        lay.pack(gains=_Gains())
    with pytest.raises(LayoutError, match="no kernel reads"):
        lay.zeros()


@pytest.mark.parametrize(
    ("parts", "match"),
    [
        ((Fields("g", _Gains), "kp"), "'kp' declared twice"),
        ((Fields("g", _Gains), Fields("g", _Gains, prefix="b_")), "role 'g' declared twice"),
        ((("v", 0),), "positive int"),
    ],
)
def test_declaration_errors(parts, match):
    with pytest.raises(LayoutError, match=match):
        Layout("bad", *parts)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(host={"nope": "-"}), r"host names no field of _Gains: \['nope'\]"),
        (dict(derived={"kp": "x"}, host={"kp": "-"}), "both derived and host"),
    ],
)
def test_fields_errors(kw, match):
    with pytest.raises(LayoutError, match=match):
        Fields("g", _Gains, **kw)


def _offset_constants(module) -> set[str]:
    """Names a module binds from ``<layout>.offsets(...)`` at module level."""
    names: set[str] = set()
    for node in ast.parse(inspect.getsource(module)).body:
        if not isinstance(node, ast.Assign) or not isinstance(node.value, ast.Call):
            continue
        f = node.value.func
        if isinstance(f, ast.Attribute) and f.attr == "offsets":
            for t in node.targets:
                elts = t.elts if isinstance(t, ast.Tuple) else [t]
                names.update(e.id for e in elts if isinstance(e, ast.Name))
    return names


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_every_offset_constant_is_read_in_its_module(name):
    """A constant taken from a layout but never used would make check_read's claim false:
    every one is loaded somewhere in the module (the kernel, or its block)."""
    mod = importlib.import_module(name)
    tree = ast.parse(inspect.getsource(mod))
    loaded = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)
              and isinstance(n.ctx, ast.Load)}  # fmt: skip
    unused = sorted(_offset_constants(mod) - loaded)
    assert not unused, f"{name}: layout constants never read: {unused}"


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_kernel_modules_have_no_hand_written_offsets(name):
    """The modules with vector layouts declare them as Layouts: no ``X = range(..)`` or
    integer-literal tuples of index constants left at module level."""
    mod = importlib.import_module(name)
    for node in ast.parse(inspect.getsource(mod)).body:
        if not isinstance(node, ast.Assign):
            continue
        targets = [e.id for t in node.targets
                   for e in (t.elts if isinstance(t, ast.Tuple) else [t])
                   if isinstance(e, ast.Name)]  # fmt: skip
        if not any(t[:2] in ("P_", "S_", "K_", "A_", "R_", "M_", "C_") for t in targets):
            continue
        v = node.value
        assert not (isinstance(v, ast.Call) and getattr(v.func, "id", "") == "range"), targets
        literals = [v] if isinstance(v, ast.Constant) else getattr(v, "elts", [])
        assert not any(isinstance(e, ast.Constant) and isinstance(e.value, int)
                       for e in literals), (name, targets)  # fmt: skip
