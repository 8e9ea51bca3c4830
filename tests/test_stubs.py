"""The hand-written ``_core.pyi`` stubs match the extension's runtime surface."""

from __future__ import annotations

import ast
import pathlib

import quadgain._core as core

STUB = pathlib.Path(core.__file__).with_name("_core.pyi")


def stub_names() -> dict[str, set[str]]:
    tree = ast.parse(STUB.read_text())
    names: dict[str, set[str]] = {"": set()}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[node.name] = {
                n.name for n in node.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("__")
            }
            names[""].add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[""].add(node.target.id)
        elif isinstance(node, ast.FunctionDef):
            names[""].add(node.name)
    return names


def test_module_level_names_match():
    runtime = {n for n in dir(core) if not n.startswith("_") or n == "__version__"}
    assert stub_names()[""] == runtime


def test_class_members_match():
    for cls, members in stub_names().items():
        if not cls:
            continue
        runtime = {n for n in dir(getattr(core, cls)) if not n.startswith("_")}
        assert members == runtime, f"{cls}: stub {sorted(members)} vs runtime {sorted(runtime)}"
