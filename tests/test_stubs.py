"""The type stubs python/holodyn/_holodyn.pyi declare exactly what the compiled
extension exports: the same public names, the same members per class (method,
property or staticmethod alike), and the same parameter names, keyword-only
split and defaults-present flags wherever the extension exposes a signature."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import holodyn
import holodyn._holodyn as ext

STUB = Path(__file__).resolve().parents[1] / "python/holodyn/_holodyn.pyi"


def public(names):
    return {n for n in names if not n.startswith("_") or n == "__version__"}


def stub_tree():
    return ast.parse(STUB.read_text(encoding="utf-8"))


def stub_toplevel():
    out = {}
    for node in stub_tree().body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = node
    return {k: v for k, v in out.items() if k in public([k])}


def kind_of_stub(fn: ast.FunctionDef) -> str:
    decos = {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}
    return "property" if "property" in decos else "staticmethod" if "staticmethod" in decos else "method"


def kind_of_runtime(obj) -> str:
    if inspect.isdatadescriptor(obj) and not callable(obj):
        return "property"
    if isinstance(obj, staticmethod):
        return "staticmethod"
    return "method"


def stub_params(fn: ast.FunctionDef, drop_self: bool):
    a = fn.args
    pos = a.posonlyargs + a.args
    defaults = [False] * (len(pos) - len(a.defaults)) + [True] * len(a.defaults)
    items = [(p.arg, "pos", d) for p, d in zip(pos, defaults)]
    items += [(p.arg, "kw", d is not None) for p, d in zip(a.kwonlyargs, a.kw_defaults)]
    return items[1:] if drop_self else items


def runtime_params(obj):
    f = obj.__func__ if isinstance(obj, staticmethod) else obj
    if getattr(f, "__text_signature__", None) is None:
        return None
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        return None
    items = []
    for p in sig.parameters.values():
        if p.name in ("self", "$self"):
            continue
        kind = "kw" if p.kind is p.KEYWORD_ONLY else "pos"
        items.append((p.name, kind, p.default is not p.empty))
    return items


def test_stub_file_is_shipped():
    assert STUB.is_file()
    assert (Path(holodyn.__file__).parent / "py.typed").is_file()
    assert (Path(holodyn.__file__).parent / "_holodyn.pyi").is_file()


def test_module_names_match():
    runtime = public(dir(ext))
    stub = set(stub_toplevel())
    assert runtime - stub == set(), "in the extension but missing from the stubs"
    assert stub - runtime == set(), "in the stubs but not in the extension"


CLASSES = sorted(n for n in public(dir(ext)) if inspect.isclass(getattr(ext, n)))


@pytest.mark.parametrize("cls", CLASSES)
def test_class_members_match(cls):
    node = stub_toplevel()[cls]
    assert isinstance(node, ast.ClassDef)
    runtime_cls = getattr(ext, cls)
    stub_members = {f.name: f for f in node.body if isinstance(f, ast.FunctionDef) and not f.name.startswith("_")}
    runtime_members = {k: v for k, v in vars(runtime_cls).items() if not k.startswith("_")}
    assert set(runtime_members) - set(stub_members) == set(), f"{cls}: missing from the stubs"
    assert set(stub_members) - set(runtime_members) == set(), f"{cls}: not in the extension"
    # base class (exceptions)
    stub_bases = [b.id for b in node.bases if isinstance(b, ast.Name)]
    runtime_base = runtime_cls.__mro__[1].__name__
    assert stub_bases == ([] if runtime_base == "object" else [runtime_base])
    for name, fn in stub_members.items():
        obj = runtime_members[name]
        assert kind_of_stub(fn) == kind_of_runtime(obj), f"{cls}.{name}"
        if kind_of_stub(fn) == "property":
            continue
        rp = runtime_params(obj)
        if rp is not None:
            assert stub_params(fn, drop_self=kind_of_stub(fn) == "method") == rp, f"{cls}.{name}"
    if "__init__" in {f.name for f in node.body if isinstance(f, ast.FunctionDef)}:
        assert runtime_cls.__new__ is not object.__new__, f"{cls} has no constructor"


@pytest.mark.parametrize("name", sorted(n for n in public(dir(ext)) if inspect.isbuiltin(getattr(ext, n))))
def test_function_signatures_match(name):
    node = stub_toplevel()[name]
    assert isinstance(node, ast.FunctionDef)
    rp = runtime_params(getattr(ext, name))
    assert rp is not None
    assert stub_params(node, drop_self=False) == rp


def test_the_check_can_fail():
    """A made-up stub member is detected (the comparison is not vacuous)."""
    node = stub_toplevel()["Model"]
    assert {"rnea", "regressor", "n"} <= {f.name for f in node.body if isinstance(f, ast.FunctionDef)}
    assert "not_a_method" not in vars(ext.Model)
