"""Each stage's options, read from its Config: what `mimika plugins --options` prints.

Generated from the pydantic models themselves (types, defaults, and the docstring under
each attribute), so the listing cannot drift from what a profile accepts. The docstrings
are read from the source here rather than by pydantic's use_attribute_docstrings, which
fails on a Config whose source cannot be tokenized (a plugin defined in a notebook or exec).
"""

from __future__ import annotations

import ast
import inspect
import itertools
import textwrap
import typing
from collections.abc import Callable, Iterator
from pathlib import PurePath

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from .plugins import Registry


def describe_type(annotation: object) -> str:
    """A short, readable spelling of a field's type: `int`, `Path | None`, `'a' | 'b'`."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(annotation))
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return " | ".join(describe_type(a) for a in typing.get_args(annotation))
    if origin is typing.Annotated:
        return describe_type(typing.get_args(annotation)[0])
    if origin is not None:
        args = ", ".join(describe_type(a) for a in typing.get_args(annotation))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    if annotation is type(None):
        return "None"
    return getattr(annotation, "__name__", str(annotation).replace("typing.", ""))


_MISSING = object()
"""No default to show: the field is required, or its default_factory cannot be called here."""


def field_default(info: FieldInfo) -> object:
    """The value `Config()` gives a field: its default, or what its default_factory makes;
    _MISSING where the field is required, or where the factory cannot be called here (one
    that takes the other fields' data, or one that fails)."""
    if info.default is not PydanticUndefined:
        return info.default
    if info.default_factory is None:
        return _MISSING
    factory = typing.cast(Callable[[], object], info.default_factory)
    try:  # one that takes the validated data fails here, with a TypeError
        return factory()
    except Exception:  # a factory may need what only a run has; the listing says "(computed)"
        return _MISSING


def describe_value(value: object) -> str:
    if isinstance(value, PurePath):
        return repr(str(value))
    return repr(value)


def describe_default(value: object, info: FieldInfo) -> str:
    """`value` as the listing spells it, from field_default or the parent's default."""
    if value is not _MISSING:
        return describe_value(value)
    if info.default_factory is not None:
        return "(computed)"
    return "(required)"


def attribute_docs(config: type) -> dict[str, str]:
    """The string literal under each annotated attribute, from the class and its bases."""
    docs: dict[str, str] = {}
    for cls in reversed(config.__mro__):
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
        except Exception:  # no source (builtins, exec'd code) or source that does not parse
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def option_lines(
    config: type[BaseModel], prefix: str = "", defaults: BaseModel | None = None
) -> Iterator[str]:
    """One line per option, nested models expanded as `section.key`.

    `defaults` is the value the parent gives this section (`lights: LightsConfig =
    LightsConfig(...)`): its fields, not the section class's own defaults, are what
    `Config()` has, and what the listing shows."""
    docs = attribute_docs(config)
    for name, info in config.model_fields.items():
        annotation = info.annotation
        key = f"{prefix}{name}"
        value = field_default(info) if defaults is None else getattr(defaults, name, _MISSING)
        section = value if isinstance(value, BaseModel) else None
        if (
            isinstance(annotation, type)
            and issubclass(annotation, BaseModel)
            and (section is not None or value is _MISSING)  # any other default is shown as is
        ):
            yield from option_lines(annotation, f"{key}.", section)
            continue
        yield f"{key}: {describe_type(annotation)} = {describe_default(value, info)}"
        doc = " ".join((info.description or docs.get(name, "")).split())
        if doc:
            yield f"    {doc}"


def describe_stages(registry: Registry, only: str | None = None) -> Iterator[str]:
    """Every registered stage (or the ones named `only`) with its options."""
    for kind, items in registry.items.items():
        for name, registration in sorted(items.items()):
            if only is not None and name != only:
                continue
            config = getattr(registration.factory, "Config", None)
            if not (isinstance(config, type) and issubclass(config, BaseModel)):
                continue
            yield f"{kind} {name} ({registration.plugin})"
            lines = list(option_lines(config))
            yield from (f"  {line}" for line in lines) if lines else ["  (no options)"]
