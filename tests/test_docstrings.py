"""Every parameter of the public API is documented in its numpydoc Parameters section (issue 22).

Like python-control's docstrings_test.py: walk every module of :mod:`refgov.core` and :mod:`refgov.export` and take every
function or class of ``refgov.__all__``; for each public function, and each public method of a
public class, parse the docstring with numpydoc and fail, naming the function and the parameter,
when a parameter of the signature has no entry. "Public": no leading underscore, defined in that
module (not re-exported), and in the module's ``__all__`` when it has one. ``self``/``cls`` and
private parameters (a leading underscore, e.g. an internal field) need no entry;
``*args``/``**kwargs`` may be documented with or without their stars; an entry ``a, b : float``
documents both ``a`` and ``b``. A class's ``__init__`` parameters belong in the
class docstring (numpydoc's convention). The fields of a record (a dataclass without its own
``__init__``, a NamedTuple) are its constructor's parameters, and may be documented under
Parameters or, the package's convention for result records, Attributes, in the docstring of the
class that defines them (a base's for inherited fields). A Protocol has no constructor to check.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import pkgutil
import warnings
from collections.abc import Callable, Iterator
from types import ModuleType

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import refgov

#: The packages whose every module is checked; the top-level API is checked besides.
PACKAGES = ("refgov.core", "refgov.export")


def _modules(package: str) -> Iterator[ModuleType]:
    root = importlib.import_module(package)
    yield root
    for info in pkgutil.walk_packages(root.__path__, prefix=package + "."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            yield importlib.import_module(info.name)


def _public(module: ModuleType) -> Iterator[tuple[str, object]]:
    names = getattr(module, "__all__", None)
    for name, obj in vars(module).items():
        if name.startswith("_") or (names is not None and name not in names):
            continue
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            yield name, obj


def _documented(doc: FunctionDoc | ClassDoc,
                sections: tuple[str, ...] = ("Parameters", "Other Parameters")) -> set[str]:
    names: set[str] = set()
    for section in sections:
        for entry in doc[section]:
            for name in entry.name.split(","):
                names.add(name.strip().lstrip("*"))
    return names


def _record_fields(cls: type) -> list[str] | None:
    """The constructor's parameters of a dataclass or a NamedTuple (its fields), else None."""
    init = cls.__dict__.get("__init__")
    code = getattr(init, "__code__", None)
    generated = init is None or getattr(code, "co_filename", "") == "<string>"
    if dataclasses.is_dataclass(cls) and generated:  # the dataclass's own __init__, not one written
        return [name for name, field in cls.__dataclass_fields__.items() if field.init]
    if issubclass(cls, tuple) and hasattr(cls, "_fields"):
        return list(cls._fields)
    return None


def _documented_fields(cls: type) -> set[str]:
    """A record's fields documented in its class docstring or a base's (where they are defined),
    under Parameters or Attributes: the fields are both, and the package's convention for result
    records is Attributes."""
    names: set[str] = set()
    for base in cls.__mro__:
        if base.__module__.startswith("refgov") and base.__doc__:
            names |= _documented(_parse(base, ClassDoc), ("Parameters", "Other Parameters",
                                                          "Attributes"))
    return names


def _signature_names(func: Callable) -> list[str]:
    try:
        signature = inspect.signature(func)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return []
    return [name for name in signature.parameters
            if name not in ("self", "cls") and not name.startswith("_")]


def _parse(obj: object, kind: type[FunctionDoc] | type[ClassDoc]) -> FunctionDoc | ClassDoc:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns of unknown sections; checked by Sphinx
        return kind(obj) if kind is FunctionDoc else kind(obj, config={"show_class_members": False})


def missing_entries(obj: object, qualname: str) -> list[str]:
    """``qualname: parameter`` for every undocumented parameter of a function or a class.

    Parameters
    ----------
    obj : function or class
        What to check; a class is checked for its constructor (in the class docstring) and for
        every public method defined in its own body.
    qualname : str
        The dotted name reported, e.g. ``refgov.core.sets.moas.maximal_admissible_set``.

    Returns
    -------
    list of str
        One ``"qualname: parameter"`` line per parameter without an entry.
    """
    found: list[str] = []
    if inspect.isclass(obj):
        fields = _record_fields(obj)
        if fields is not None:
            documented = _documented_fields(obj)
            wanted = fields
        else:
            init = obj.__dict__.get("__init__")
            protocol = getattr(obj, "_is_protocol", False)  # no constructor of its own
            wanted = [] if init is None or protocol else _signature_names(init)
            documented = _documented(_parse(obj, ClassDoc))
        found += [f"{qualname}: {name}" for name in wanted
                  if not name.startswith("_") and name.lstrip("*") not in documented]
        for name, member in vars(obj).items():
            if name.startswith("_"):
                continue
            func = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
            if inspect.isfunction(func):
                found += missing_entries(func, f"{qualname}.{name}")
        return found
    documented = _documented(_parse(obj, FunctionDoc))
    return [f"{qualname}: {name}" for name in _signature_names(obj) if name not in documented]


@functools.cache
def _targets(packages: tuple[str, ...] = PACKAGES) -> dict[str, object]:
    targets: dict[str, object] = {}
    for package in packages:
        for module in _modules(package):
            for name, obj in _public(module):
                targets[f"{module.__name__}.{name}"] = obj
    for name in refgov.__all__:
        obj = getattr(refgov, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            targets.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
    return targets


@pytest.mark.parametrize("qualname", sorted(_targets()))
def test_every_parameter_documented(qualname: str) -> None:
    missing = missing_entries(_targets()[qualname], qualname)
    assert not missing, "no Parameters entry for:\n" + "\n".join(missing)


# The same check over other packages: python tests/test_docstrings.py refgov.jobs refgov.flight
if __name__ == "__main__":
    import sys

    for package in sys.argv[1:] or PACKAGES:
        found = [line for qualname, obj in sorted(_targets((package,)).items())
                 if qualname.startswith(package + ".")
                 for line in missing_entries(obj, qualname)]
        print(f"{package}: {len(found)} missing", *found, sep="\n  ")
