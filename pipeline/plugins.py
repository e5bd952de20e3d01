"""Plugin loading: every plugin, built-in or not, comes through entry points of group "mimika".

A fresh manager per pipeline (and per test) keeps runs independent. A plugin that
fails to import is reported and skipped, so one broken package cannot stop the
rest loading (MIMIKA_STRICT_PLUGINS=1 makes it fatal); MIMIKA_PLUGINS=a,b limits
what loads.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import logging
import os
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from importlib import metadata
from typing import Any

import pluggy

from . import hookspecs
from .errors import PluginError

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "mimika"

KIND_HOOKS: dict[str, str] = {
    "synthesizer": "mimika_synthesizers",
    "mapper": "mimika_mappers",
    "animator": "mimika_animators",
    "renderer": "mimika_renderers",
    "audio": "mimika_audio_sinks",
    "transcript_format": "mimika_transcript_formats",
    "face_model": "mimika_face_models",
    "responder": "mimika_responders",
    "listener": "mimika_listeners",
    "exporter": "mimika_exporters",
    "section_check": "mimika_section_checks",
    "phonemizer": "mimika_phonemizers",
    "aligner": "mimika_aligners",
    "recognizer": "mimika_recognizers",
    "shading": "mimika_shadings",
    "page": "mimika_pages",
}


@dataclass(frozen=True)
class Deferred:
    """A factory named by "package.module:Attribute", imported when a run first uses it: a
    plugin registers every stage it offers without importing them, so a command pays for
    the stages it builds, not for every installed one (`mimika align` imported the renderers,
    the page and the synthesizers, a third of its start)."""

    target: str
    call: bool = False
    """The factory is what calling the target returns (a format registered as an instance)."""

    def load(self) -> Any:
        module, _, attribute = self.target.partition(":")
        value: Any = importlib.import_module(module)
        for part in attribute.split("."):
            value = getattr(value, part)
        return value() if self.call else value


@dataclass(frozen=True)
class Registration:
    kind: str
    name: str
    source: Any
    """The factory, or a `Deferred` one (see `factory`)."""
    plugin: str

    @functools.cached_property
    def factory(self) -> Any:
        """The registered factory, a deferred one imported now (a failed import is this
        plugin's error, in one line, where a hook's own failure would have been reported)."""
        if not isinstance(self.source, Deferred):
            return self.source
        try:
            return self.source.load()
        except Exception as exc:  # a plugin's import may fail in any way; say whose it is
            raise PluginError(
                f"{self.kind} '{self.name}' (plugin '{self.plugin}') failed to import "
                f"{self.source.target}: {type(exc).__name__}: {exc}"
            ) from exc


@dataclass(frozen=True)
class PluginInfo:
    name: str
    source: str
    """The distribution (and version) that declared the entry point, or "direct"."""
    module: str
    error: str | None = None
    needs: str | None = None
    """The install line for the extras its entry point names and the machine lacks, e.g.
    "pip install 'mimika[listen]'"; its stages then refuse to build, with that line."""


@dataclass
class Registry:
    """Everything the loaded plugins registered, by kind and name."""

    items: dict[str, dict[str, Registration]] = field(default_factory=lambda: {k: {} for k in KIND_HOOKS})
    plugins: list[PluginInfo] = field(default_factory=list)

    def add(self, kind: str, name: str, factory: Any, plugin: str) -> None:
        existing = self.items[kind].get(name)
        if existing is not None:
            raise PluginError(
                f"plugins '{existing.plugin}' and '{plugin}' both register a {kind} named '{name}'"
            )
        self.items[kind][name] = Registration(kind, name, factory, plugin)

    def load_all(self) -> None:
        """Import every deferred factory now, as `mimika plugins` does to show what would
        fail: a plugin whose stage cannot import is marked with that one-line error."""
        for items in self.items.values():
            for registration in items.values():
                try:
                    _ = registration.factory
                except PluginError as exc:
                    self.mark_failed(registration.plugin, str(exc))

    def mark_failed(self, plugin: str, message: str) -> None:
        for i, info in enumerate(self.plugins):
            if info.name == plugin:
                if info.error is None or message not in info.error:
                    error = f"{info.error}; {message}" if info.error else message
                    self.plugins[i] = replace(info, error=error)
                return
        self.plugins.append(PluginInfo(plugin, "direct", plugin, error=message))

    def names(self, kind: str) -> list[str]:
        return sorted(self.items[kind])

    def get(self, kind: str, name: str) -> Registration:
        try:
            registration = self.items[kind][name]
        except KeyError:
            raise PluginError(unknown_name_message(kind, name, self.names(kind))) from None
        needs = next((p.needs for p in self.plugins if p.name == registration.plugin and p.needs), None)
        if needs is not None:
            raise PluginError(f"{kind} '{name}' (plugin '{registration.plugin}') is not installed: {needs}")
        return registration


def unknown_name_message(kind: str, name: str, installed: Iterable[str]) -> str:
    installed = sorted(installed)
    hint = did_you_mean(name, installed)
    listing = ", ".join(installed) if installed else "none"
    return f"unknown {kind} '{name}'{hint} (installed: {listing})"


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """The "did you mean" hint of a one-line error: the choice closest to a mistyped `word`, or ""."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def make_plugin_manager(
    extra_plugins: Iterable[tuple[str, object]] = (),
) -> tuple[pluggy.PluginManager, list[PluginInfo]]:
    """A new manager with every entry-point plugin, plus `extra_plugins` (name, module)."""
    pm = pluggy.PluginManager("mimika")
    pm.add_hookspecs(hookspecs)
    infos: list[PluginInfo] = []
    strict = _strict()
    wanted = _wanted_plugins()
    for entry_point in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if wanted is not None and entry_point.name not in wanted:
            continue
        source = _source_of(entry_point)
        if pm.has_plugin(entry_point.name):
            raise PluginError(
                f"two distributions declare a plugin named '{entry_point.name}' (one is {source})"
            )
        try:
            module = entry_point.load()
        except Exception as exc:  # a plugin's import may fail in any way; report, don't crash
            message = f"plugin '{entry_point.name}' ({source}) failed to import: {type(exc).__name__}: {exc}"
            if strict:
                raise PluginError(message) from exc
            log.warning("%s; skipped", message)
            infos.append(PluginInfo(entry_point.name, source, entry_point.module, error=str(exc)))
            continue
        pm.register(module, name=entry_point.name)
        infos.append(
            PluginInfo(
                entry_point.name, source, entry_point.module, needs=_missing_extra(entry_point, module)
            )
        )
    for name, module in extra_plugins:
        pm.register(module, name=name)
        infos.append(PluginInfo(name, "direct", getattr(module, "__name__", repr(module))))
    pm.check_pending()
    return pm, infos


def build_registry(pm: pluggy.PluginManager, infos: list[PluginInfo] | None = None) -> Registry:
    """Ask each plugin's hooks, one plugin at a time, so that every name knows its plugin.

    A hook that raises (say, its lazy import of a missing dependency) is reported and
    skipped like a failed import: its plugin's other hooks still count, and `mimika
    plugins` shows the error. MIMIKA_STRICT_PLUGINS=1 makes it fatal."""
    registry = Registry(plugins=list(infos or []))
    for kind, hook_name in KIND_HOOKS.items():
        for plugin, call in each_plugins_hook(pm, hook_name):
            offered: list[tuple[str, Any]] = []

            def register(name: str, factory: Any, _offered: list[tuple[str, Any]] = offered) -> None:
                _offered.append((name, factory))

            try:
                call(register=register)
            except Exception as exc:  # a plugin's hook may fail in any way; report, don't crash
                _record_hook_failure(registry, plugin, hook_name, exc)
                continue
            for name, factory in offered:
                registry.add(kind, name, factory, plugin)
    return registry


def each_plugins_hook(pm: pluggy.PluginManager, hook_name: str) -> Iterator[tuple[str, Callable[..., Any]]]:
    """(plugin name, a caller of its implementation alone) for each plugin that implements
    `hook_name`: through pluggy, so the hookspec's arguments are checked and every wrapper of
    the hook still wraps, while what a plugin registers, or how it fails, is known to be its own."""
    impls = getattr(pm.hook, hook_name).get_hookimpls()
    plain = [impl for impl in impls if not (impl.hookwrapper or impl.wrapper)]
    for impl in plain:
        others = [other.plugin for other in plain if other.plugin is not impl.plugin]
        yield impl.plugin_name, pm.subset_hook_caller(hook_name, remove_plugins=others)


def call_each_guarded(pm: pluggy.PluginManager, hook_name: str, **kwargs: Any) -> None:
    """Call a hook plugin by plugin with the same report-and-skip policy as imports."""
    for plugin, call in each_plugins_hook(pm, hook_name):
        try:
            call(**kwargs)
        except Exception as exc:  # a plugin's hook may fail in any way; report, don't crash
            message = f"plugin '{plugin}' failed in {hook_name}: {type(exc).__name__}: {exc}"
            if _strict():
                raise PluginError(message) from exc
            log.warning("%s; skipped", message)


def _record_hook_failure(registry: Registry, plugin: str, hook_name: str, exc: Exception) -> None:
    message = f"plugin '{plugin}' failed in {hook_name}: {type(exc).__name__}: {exc}"
    if _strict():
        raise PluginError(message) from exc
    log.warning("%s; skipped", message)
    registry.mark_failed(plugin, message)


def load_registry(extra_plugins: Iterable[tuple[str, object]] = ()) -> Registry:
    """A fresh manager's registry: runs (and tests) that load their own stay independent."""
    pm, infos = make_plugin_manager(extra_plugins)
    return build_registry(pm, infos)


class _Command:
    manager: tuple[pluggy.PluginManager, list[PluginInfo]] | None = None
    registry: Registry | None = None


def use_for_command(pm: pluggy.PluginManager, infos: list[PluginInfo]) -> None:
    """The `mimika` command loaded its plugins once (and warned once): its subcommands build
    their registry from this manager, on first use (`mimika --help` builds none)."""
    _Command.manager, _Command.registry = (pm, infos), None


def command_registry() -> Registry:
    """The running command's registry, or a fresh one where no command loaded plugins (a
    library caller, a click test runner)."""
    if _Command.registry is None:
        if _Command.manager is None:
            return load_registry()
        _Command.registry = build_registry(*_Command.manager)
    return _Command.registry


def installed_registry() -> Registry:
    """The running command's registry, or the installed plugins' loaded once per process: what
    a capability lookup without a run's registry reads (loading one costs a tenth of a second,
    which an aligner asking for espeak twice a recording should not pay each time)."""
    if _Command.manager is not None:
        return command_registry()
    return _installed_plugins_registry()


@functools.lru_cache(maxsize=1)
def _installed_plugins_registry() -> Registry:
    return load_registry()


def lazy_attributes(package: str, public: dict[str, str]) -> Callable[[str], Any]:
    """A module `__getattr__` for a plugin package's public face: each name is imported from
    its submodule (`{"export_run": ".export"}`) on first use, so loading the plugin stays cheap
    and other plugins import the package, never its modules."""

    def attribute(name: str) -> Any:
        if name not in public:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(public[name], package), name)

    return attribute


def _strict() -> bool:
    return os.environ.get("MIMIKA_STRICT_PLUGINS", "") not in ("", "0")


def _wanted_plugins() -> set[str] | None:
    value = os.environ.get("MIMIKA_PLUGINS", "").strip()
    return {name.strip() for name in value.split(",") if name.strip()} if value else None


def _source_of(entry_point: metadata.EntryPoint) -> str:
    dist = getattr(entry_point, "dist", None)
    if dist is None:
        return "unknown distribution"
    name, version, _ = _about(dist)
    return f"{name} {version}"


@functools.cache
def _about(dist: metadata.Distribution) -> tuple[str, str, tuple[str, ...]]:
    """Name, version and requirements, from one parse of the distribution's metadata (each of
    `dist.name`, `.version` and `.requires` parses it anew: 36 parses were 57 ms of a start)."""
    meta = dist.metadata
    return meta["Name"] or "", meta["Version"] or "", tuple(meta.get_all("Requires-Dist") or ())


def _missing_extra(entry_point: metadata.EntryPoint, module: object) -> str | None:
    """The pip line for the extra of its distribution a plugin says it needs (its module's
    `MIMIKA_EXTRA = "listen"`) where that extra's requirements are not installed, else None.
    Plugins import their libraries lazily, so a core install still loads them and
    `mimika plugins` can say what each lacks."""
    extra = getattr(module, "MIMIKA_EXTRA", None)
    dist = getattr(entry_point, "dist", None)
    if not isinstance(extra, str) or dist is None:
        return None
    name, _, requirements = _about(dist)
    for requirement in requirements:
        wanted_name, _, marker = requirement.partition(";")
        wanted = re.match(r"[A-Za-z0-9._-]+", wanted_name.strip())
        extras = {_normalized(e) for e in re.findall(r"extra\s*==\s*['\"]([^'\"]+)['\"]", marker)}
        if _normalized(extra) in extras and wanted and not _is_installed(wanted.group()):
            return f"pip install '{name}[{extra}]'"
    return None


@functools.cache
def _is_installed(name: str) -> bool:
    """By the distribution's folder name: reading every installed distribution's metadata
    instead cost 0.4 s of each command's start."""
    try:
        metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return False
    return True


def _normalized(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()
