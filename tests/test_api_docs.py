"""Every public name a script reaches (`vmscap.__all__`, `vmscap.identify.__all__`) says what it is:
a docstring of its own on each class and function, and on each public method and property of those
classes (a dataclass's or NamedTuple's generated `Name(field, ...)` text is no docstring)."""

from __future__ import annotations

import inspect

import pytest

import vmscap
import vmscap.identify

MODULES = (vmscap, vmscap.identify)


def _own_doc(obj) -> str:
    doc = (getattr(obj, "__doc__", None) or "").strip()
    name = getattr(obj, "__name__", "")
    return "" if inspect.isclass(obj) and doc.startswith(f"{name}(") else doc


def _members(cls):
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        target = member.fget if isinstance(member, property) else getattr(member, "func", member)
        target = getattr(target, "__func__", target)
        if isinstance(member, property) or inspect.isfunction(target):
            yield name, target


def public_names():
    for module in MODULES:
        for name in module.__all__:
            yield module.__name__, name, getattr(module, name)


def test_every_public_name_is_documented():
    missing = []
    for module, name, obj in public_names():
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue  # a constant (METHODS): its comment in the source
        if not _own_doc(obj):
            missing.append(f"{module}.{name}")
        if inspect.isclass(obj):
            missing += [f"{module}.{name}.{m}" for m, f in _members(obj) if not _own_doc(f)]
    assert not missing, "undocumented: " + ", ".join(missing)


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_the_check_sees_what_it_checks(module):
    """The names are there, and a class without a docstring of its own would be caught."""
    assert module.__all__ and all(hasattr(module, n) for n in module.__all__)

    class Bare:
        def method(self):
            pass

    assert not _own_doc(Bare) and [m for m, f in _members(Bare) if not _own_doc(f)] == ["method"]
