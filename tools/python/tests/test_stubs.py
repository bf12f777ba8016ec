"""The type stubs (`_native.pyi`) name what the extension module has: every class, function
and method in them exists at run time, and every public name of the module is in them."""

import ast
from pathlib import Path

import udq_rac
from udq_rac import _native

STUBS = Path(__file__).resolve().parents[1] / "python/udq_rac/_native.pyi"


def stub_tree():
    return ast.parse(STUBS.read_text())


def test_every_stub_exists_in_the_module_and_every_public_name_has_a_stub():
    # TypedDicts (and their subclasses) describe dicts: stubs only.
    dicts = {"TypedDict"}
    classes = []
    for n in stub_tree().body:
        if isinstance(n, ast.ClassDef):
            if any(getattr(b, "id", None) in dicts for b in n.bases):
                dicts.add(n.name)
            else:
                classes.append(n)
    functions = [n.name for n in stub_tree().body if isinstance(n, ast.FunctionDef)]
    missing = [c.name for c in classes if not hasattr(_native, c.name)]
    missing += [f for f in functions if not hasattr(_native, f)]
    for c in classes:
        runtime = getattr(_native, c.name, None)
        for m in c.body:
            if isinstance(m, ast.FunctionDef) and not m.name.startswith("__") and not hasattr(runtime, m.name):
                missing.append(f"{c.name}.{m.name}")
    assert missing == []
    stubbed = {c.name for c in classes} | set(functions)
    public = {n for n in dir(_native) if not n.startswith("_")}
    assert public - stubbed == set()
    assert {"GoalClient", "RejectedError", "SupersededError", "AbortedError", "PeerLostError"} <= set(udq_rac.__all__)
