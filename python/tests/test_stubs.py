"""The type stubs describe the extension as it is: every public name, class member and
function of ``_native`` is in ``_native.pyi`` and nothing else is."""

import ast
from pathlib import Path

import moons_fps
from moons_fps import _native

STUBS = Path(moons_fps.__file__).with_name("_native.pyi")
# Names the stub defines for its own annotations only.
ALIASES = {"StrPath", "Ranges", "PlannerName", "Outcome"}


def _stubbed():
    tree = ast.parse(STUBS.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            names = set()
            for n in node.body:
                if isinstance(n, ast.FunctionDef):
                    names.add(n.name)
                elif isinstance(n, ast.AnnAssign):
                    names.add(n.target.id)
            members[node.name] = names
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        elif isinstance(node, ast.Assign):
            top.update(t.id for t in node.targets)
    return top - ALIASES, members


def test_every_public_name_is_stubbed():
    top, _ = _stubbed()
    actual = {n for n in dir(_native) if not n.startswith("_")}
    assert top == actual


def test_class_members_match():
    _, members = _stubbed()
    exception_attrs = {"file", "line", "keyword", "code", "fpus", "verification"}
    for cls, names in members.items():
        real = {n for n in dir(getattr(_native, cls)) if not n.startswith("_")}
        if issubclass(getattr(_native, cls), BaseException):
            assert names <= exception_attrs, cls
            continue
        public = {n for n in names if not n.startswith("_")}
        assert public == real, cls


def test_package_exports_the_extension():
    assert set(moons_fps.__all__) >= {n for n in dir(_native) if not n.startswith("_")}
