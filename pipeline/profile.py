"""YAML profiles: which plugin runs each stage, and its settings, validated up front.

Every mistake is one line that names the file and the key path, with a "did you
mean" where a near name exists, e.g.
`profiles/x.yaml: renderer.sise: unknown key (did you mean 'size'?)`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from .errors import ConfigError, PluginError
from .files import file_kind, read_limited
from .limits import limit
from .plugins import Registry, did_you_mean
from .stages import STAGE_KINDS, Stage, StageConfig

STAGE_SECTIONS: tuple[str, ...] = tuple(STAGE_KINDS)
FRAMEWORK_SECTIONS: tuple[str, ...] = ("live",)
"""Mapping sections of the framework itself: the live driver's. A plugin adds its own
(the assistant's `responder:` and `serve:`, the listener's) by registering a check for it
(`mimika_section_checks`), and such a section validates as these do."""
OTHER_KEYS: tuple[str, ...] = ("extends", "description")


def mapping_sections(registry: Registry | None) -> tuple[str, ...]:
    """The mapping sections a profile may hold beside the stages: the framework's and every
    section a loaded plugin registered."""
    owned = tuple(sorted(registry.items["section_check"])) if registry is not None else ()
    return (*FRAMEWORK_SECTIONS, *owned)


def shipped_profiles_dir() -> Path:
    """The ready profiles: package data of an installed wheel, or the checkout's profiles/ folder."""
    try:
        return Path(str(resources.files("mimika.profiles")))
    except ModuleNotFoundError:  # running from a source tree that was never installed
        return Path(__file__).resolve().parent.parent / "profiles"


PROFILES_DIR = shipped_profiles_dir()


@dataclass(frozen=True)
class StageSpec:
    section: str
    use: str
    factory: type[Stage]
    config: StageConfig
    plugin: str


@dataclass(frozen=True)
class Profile:
    name: str
    path: Path | None
    stages: dict[str, StageSpec]
    data: dict[str, Any] = field(repr=False)
    """The merged YAML, after `extends:` and `--set`."""
    origins: dict[str, str] = field(default_factory=dict, repr=False)
    """Which file (or --set) each section came from, for error messages."""

    def section(self, name: str) -> dict[str, Any]:
        return dict(self.data.get(name) or {})

    def origin(self, section: str) -> str:
        if section in self.origins:
            return self.origins[section]
        return shown(self.path) if self.path else self.name


def profile_dirs() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("MIMIKA_PROFILE_PATH", "").split(os.pathsep) if p]
    return [*extra, PROFILES_DIR]


def list_profiles() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for folder in profile_dirs():
        for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else ():
            found.setdefault(path.stem, path)
    return found


def find_profile(name_or_path: str) -> Path:
    candidate = Path(name_or_path).expanduser()
    if candidate.suffix in (".yaml", ".yml") or os.sep in name_or_path:
        kind = file_kind(candidate)
        if kind == "missing":
            raise ConfigError(f"{name_or_path}: profile file not found")
        if kind not in (None, "a regular file"):
            raise ConfigError(f"{name_or_path}: is {kind}, not a profile file")
        return candidate
    known = list_profiles()
    if name_or_path not in known:
        raise ConfigError(
            f"unknown profile '{name_or_path}'{did_you_mean(name_or_path, known)}"
            f" (available: {', '.join(sorted(known)) or 'none'})"
        )
    return known[name_or_path]


MAX_VALUES = 100_000
"""Most values (scalars, lists, mappings) one profile may hold: YAML aliases can make a
small file stand for billions, and everything after the parse walks them."""


def read_profile_file(path: Path) -> dict[str, Any]:
    raw = read_limited(path, int(limit("max_profile_bytes")), shown(path), "MIMIKA_MAX_PROFILE_BYTES")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{shown(path)}: cannot read profile (not UTF-8: byte {exc.start})") from None
    data = load_yaml(text, shown(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"{shown(path)}: a profile must be a mapping of sections, not {type(data).__name__}"
        )
    return data


def load_yaml(text: str, where: str) -> Any:
    """`yaml.safe_load`, with every failure (a syntax error, nesting deeper than max_nesting,
    an alias bomb) as one line naming `where`."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"{where}:{mark.line + 1}" if mark else where
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{at}: invalid YAML ({problem})") from None
    except RecursionError:
        raise ConfigError(f"{where}: nested more than {limit('max_nesting')} levels deep") from None
    check_shape(data, where)
    return data


def check_shape(data: Any, where: str) -> None:
    """At most max_nesting levels of lists and mappings and MAX_VALUES values in all,
    walked without recursion (so the walk itself cannot overflow or run for ever)."""
    cap = int(limit("max_nesting"))
    stack: list[tuple[Any, int]] = [(data, 0)]
    seen = 0
    while stack:
        value, depth = stack.pop()
        seen += 1
        if seen > MAX_VALUES:
            raise ConfigError(f"{where}: more than {MAX_VALUES:,} values (YAML aliases that expand?)")
        if isinstance(value, (dict, list)):
            if depth >= cap:
                raise ConfigError(f"{where}: nested more than {cap} levels deep")
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth + 1) for child in children)


def shown(path: Path | str) -> str:
    """`path` as the user would type it: relative to the working folder when inside it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


class _Origins:
    """Which file set each section's keys, so an error points at the file to edit."""

    def __init__(self) -> None:
        self.by_section: dict[str, str] = {}

    def of(self, section: str, fallback: str) -> str:
        return self.by_section.get(section, fallback)


def _load_merged(
    path: Path, origins: _Origins, sections: tuple[str, ...], seen: tuple[Path, ...] = ()
) -> dict[str, Any]:
    resolved = path.resolve()
    if resolved in seen:
        chain = " -> ".join(p.name for p in (*seen, resolved))
        raise ConfigError(f"{shown(path)}: extends: profiles extend each other in a loop ({chain})")
    data = read_profile_file(path)
    for key in data:
        if key not in STAGE_SECTIONS and key not in sections and key not in OTHER_KEYS:
            hint = did_you_mean(str(key), STAGE_SECTIONS + sections + OTHER_KEYS)
            raise ConfigError(f"{shown(path)}: {key}: unknown section{hint}")
    merged: dict[str, Any] = {}
    parent = data.get("extends")
    if parent is not None:
        if not isinstance(parent, str):
            raise ConfigError(f"{shown(path)}: extends: must be a profile name or path")
        parent_path = find_profile(parent) if not parent.endswith((".yaml", ".yml")) else path.parent / parent
        merged = _load_merged(parent_path, origins, sections, (*seen, resolved))
    for key, value in data.items():
        if key == "extends":
            continue
        if key in STAGE_SECTIONS or key in sections:
            if value is None:
                value = {}
            if not isinstance(value, dict):
                raise ConfigError(f"{shown(path)}: {key}: must be a mapping such as {{use: name, ...}}")
            base = merged.get(key) or {}
            if "use" in value and value["use"] != base.get("use"):
                base = {}  # another plugin: the parent's settings were for the old one
            merged[key] = {**base, **value}
            origins.by_section[key] = shown(path)
        else:
            merged[key] = value
    return merged


def apply_overrides(
    data: dict[str, Any], overrides: Iterable[str], origins: _Origins, sections: tuple[str, ...]
) -> None:
    """`section.key=value` (value read as YAML, so 60 is an int and [1, 2] a list)."""
    for item in overrides:
        key_path, sep, raw = item.partition("=")
        parts = key_path.strip().split(".")
        if not sep or len(parts) < 2 or not all(parts):
            raise ConfigError(f"--set {item}: expected section.key=value, e.g. renderer.fps=60")
        section = parts[0]
        if section not in STAGE_SECTIONS and section not in sections:
            known = STAGE_SECTIONS + sections
            raise ConfigError(f"--set {item}: unknown section '{section}'{did_you_mean(section, known)}")
        if len(parts) > int(limit("max_nesting")):
            raise ConfigError(f"--set {item[:60]}: nested more than {limit('max_nesting')} levels deep")
        try:
            value = load_yaml(raw, f"--set {key_path}") if raw.strip() else ""
        except ConfigError as exc:
            if "invalid YAML" not in str(exc):
                raise
            value = raw
        target = data.setdefault(section, {})
        if parts[1] == "use" and len(parts) == 2 and value != target.get("use"):
            target.clear()
        for part in parts[1:-1]:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ConfigError(f"--set {item}: {'.'.join(parts[:-1])} is not a mapping")
        target[parts[-1]] = value
        origins.by_section[section] = "--set"


def load_profile(
    name_or_path: str,
    registry: Registry,
    overrides: Iterable[str] = (),
    sections: Iterable[str] | None = None,
) -> Profile:
    """Read, merge and validate a profile; `sections` limits which stages are checked."""
    path = find_profile(name_or_path)
    origins = _Origins()
    known = mapping_sections(registry)
    data = _load_merged(path, origins, known)
    apply_overrides(data, overrides, origins, known)
    wanted = tuple(sections) if sections is not None else STAGE_SECTIONS
    stages = {s: _stage_spec(s, data.get(s) or {}, registry, origins.of(s, shown(path))) for s in wanted}
    return Profile(name=path.stem, path=path, stages=stages, data=data, origins=dict(origins.by_section))


def _stage_spec(section: str, raw: dict[str, Any], registry: Registry, origin: str) -> StageSpec:
    settings = dict(raw)
    if "use" not in settings:
        installed = ", ".join(registry.names(section)) or "none"
        raise ConfigError(
            f"{origin}: {section}.use: missing: name the {section} plugin (installed: {installed}), "
            "or start the profile with `extends: default`"
        )
    use = settings.pop("use")
    if use is None:
        use = "null"  # YAML reads a bare `use: null` as nothing; the null plugin is what is meant
    if not isinstance(use, str):
        raise ConfigError(f"{origin}: {section}.use: must be a plugin name")
    try:
        registration = registry.get(section, use)
    except PluginError as exc:
        raise ConfigError(f"{origin}: {section}.use: {exc}") from None
    factory = registration.factory
    config = validate_section(factory.Config, settings, f"{origin}: {section}")
    return StageSpec(section, use, factory, config, registration.plugin)


def validate_section(model: type[BaseModel], settings: dict[str, Any], where: str) -> Any:
    """`settings` as `model`, or a one-line ConfigError naming `where` and the key: how every
    profile section is checked, a third-party plugin's too."""
    try:
        return model.model_validate(settings)
    except ValidationError as exc:
        raise ConfigError(f"{where}.{_describe(model, exc)}") from None


def _describe(model: type[BaseModel], exc: ValidationError) -> str:
    error = exc.errors()[0]
    loc = [str(part) for part in error["loc"]]
    key = ".".join(loc)
    if error["type"] == "extra_forbidden":
        return f"{key}: unknown key{did_you_mean(loc[-1], _field_names(model, loc[:-1]))}"
    if error["type"] == "missing":
        return f"{key}: required key is missing"
    message = error["msg"]
    message = message[:1].lower() + message[1:]
    return f"{key}: {message} (got {error.get('input')!r})"


def _field_names(model: type[BaseModel], path: list[str]) -> list[str]:
    """Field names of the (nested) model at `path`, for "did you mean"."""
    for part in path:
        info = model.model_fields.get(part)
        annotation = getattr(info, "annotation", None)
        if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
            return []
        model = annotation
    return list(model.model_fields)
