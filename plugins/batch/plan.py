"""From checked manifest items to tasks: paths made absolute, each item's profile validated,
its output names fixed, and the hash of everything that decides its output.

Done in the main process before any work, so a bad profile or `set` key on line 9,000 is an
error (exit 2) now, and a rerun can tell which items would come out the same.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mimika.pipeline.api import ConfigError, Profile, Registry, __version__, limit, load_profile, pick_writer

from .manifest import Item, Manifest

RESULTS_NAME = "results.jsonl"
NULL_SUFFIX = ".null.json"
"""What an item rendered by the `null` renderer leaves: its frame count, duration and digest."""
PLACEHOLDER_TRANSCRIPT = "transcript.jsonl"
PLACEHOLDER_AUDIO = "recording.wav"
"""Stand for an item's files while its profile is validated (the files are read at run time)."""
HASH_VERSION = 1


@dataclass(frozen=True)
class Task:
    """Everything a worker needs for one item; plain data, so it pickles for a process or Ray."""

    id: str
    line: int
    kind: str
    text: str | None
    text_file: str | None
    transcript: str | None
    audio: str | None
    profile: str
    overrides: tuple[str, ...]
    exports: tuple[str, ...]
    render_suffix: str | None
    """The renderer's file extension ('.mp4'; '' for a folder of frames); None for `null`."""
    outputs: tuple[str, ...]
    """Names under out_dir, the rendered one first."""
    out_dir: str
    work_dir: str
    """The folder the command ran in: a profile's own relative paths are read from here."""
    input_hash: str
    attempt: int = 1

    def retried(self) -> Task:
        return replace(self, attempt=self.attempt + 1)

    def stage_overrides(self) -> list[str]:
        """The --set list the worker builds with (the source's overrides first, so that the
        item's own `synthesizer.*` keys apply to the replay or recording synthesizer)."""
        return [*source_overrides(self.kind, self.transcript, self.audio), *self.overrides]


def source_overrides(kind: str, transcript: str | None, audio: str | None) -> list[str]:
    """A transcript is replayed (with its WAV); a recording goes through alignment."""
    if kind == "transcript":
        found = ["synthesizer.use=replay", f"synthesizer.transcript={json.dumps(transcript)}"]
        return found + ([f"synthesizer.audio={json.dumps(audio)}"] if audio else [])
    if kind == "audio":
        return ["synthesizer.use=recording", f"synthesizer.path={json.dumps(audio)}"]
    return []


def plan_tasks(
    manifest: Manifest,
    registry: Registry,
    out_dir: Path,
    profile: str,
    overrides: Iterable[str],
) -> list[Task]:
    """One task per item, or a ConfigError naming the manifest line whose profile, `set` or
    `export` cannot be used."""
    base_overrides = tuple(overrides)
    profiles: dict[tuple[Any, ...], tuple[Profile, str | None]] = {}
    formats = _export_formats(registry)
    owners: dict[str, int] = {}
    tasks = []
    for item in manifest.items:
        where = f"{manifest.path}:{item.line}"
        profile_name = _profile_ref(item.profile or profile, manifest.folder if item.profile else Path.cwd())
        item_overrides = (*base_overrides, *item.overrides)
        key = (profile_name, item.kind in ("transcript", "audio") and item.kind, item_overrides)
        if key not in profiles:
            profiles[key] = _load(profile_name, registry, item, item_overrides, where)
        loaded, suffix = profiles[key]
        outputs = _outputs(item, suffix, formats, where)
        for name in outputs:
            clash = owners.setdefault(name.casefold(), item.line)
            if clash != item.line:
                raise ConfigError(f"{where}: output {name} is also line {clash}'s output")
        task = Task(
            id=item.id,
            line=item.line,
            kind=item.kind,
            text=item.text,
            profile=profile_name,
            overrides=item_overrides,
            exports=item.exports,
            render_suffix=suffix,
            outputs=outputs,
            out_dir=str(out_dir.resolve()),
            work_dir=str(Path.cwd().resolve()),
            input_hash="",
            text_file=_absolute(item.text_file, manifest.folder),
            transcript=_absolute(item.transcript, manifest.folder),
            audio=_absolute(item.audio, manifest.folder),
        )
        tasks.append(replace(task, input_hash=input_hash(task, loaded)))
    return tasks


def _profile_ref(name: str, folder: Path) -> str:
    """A profile path made absolute (workers may run elsewhere); a profile name as it is."""
    if name.endswith((".yaml", ".yml")) or os.sep in name:
        return str((folder / Path(name).expanduser()).resolve())
    return name


def _absolute(path: str | None, folder: Path) -> str | None:
    return None if path is None else str((folder / Path(path).expanduser()).resolve())


def _load(
    profile: str, registry: Registry, item: Item, overrides: tuple[str, ...], where: str
) -> tuple[Profile, str | None]:
    """The item's profile, validated, and the extension its renderer writes."""
    if item.kind == "audio" and "recording" not in registry.items.get("synthesizer", {}):
        raise ConfigError(
            f"{where}: audio: aligning a recording needs the align plugin (synthesizer 'recording'), "
            "which is not installed; give its transcript"
        )
    placeholders = source_overrides(item.kind, PLACEHOLDER_TRANSCRIPT, PLACEHOLDER_AUDIO)
    try:
        loaded = load_profile(profile, registry, [*placeholders, *overrides])
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    renderer = loaded.stages["renderer"]
    if getattr(renderer.factory, "writes_file", False):  # a Renderer's flag
        return loaded, Path(str(getattr(renderer.config, "path", ""))).suffix
    if renderer.use == "null":
        return loaded, None
    raise ConfigError(
        f"{where}: renderer '{renderer.use}' writes no file; a batch needs one that does (video, frames, "
        "snapshot) or null"
    )


def _export_formats(registry: Registry) -> dict[str, Any]:
    """The registered transcript formats (the interop plugin's, the core's, a third party's)."""
    return {name: reg.factory for name, reg in registry.items["transcript_format"].items()}


def _outputs(item: Item, suffix: str | None, formats: dict[str, Any], where: str) -> tuple[str, ...]:
    rendered = item.id + (NULL_SUFFIX if suffix is None else suffix)
    names = [rendered]
    for ext in item.exports:
        if ext.lower() != "csv":
            if not formats:
                raise ConfigError(f"{where}: export: needs the interop plugin, which is not installed")
            try:
                pick_writer(Path(f"x.{ext}"), formats)
            except ConfigError:
                known = sorted(
                    {
                        e.lstrip(".")
                        for f in formats.values()
                        if getattr(f, "can_write", False)
                        for e in f.extensions
                    }
                    | {"csv"}
                )
                raise ConfigError(
                    f"{where}: export: cannot write '{ext}' (known: {', '.join(known)})"
                ) from None
        name = f"{item.id}.{ext}"
        if name.casefold() in (n.casefold() for n in names):
            raise ConfigError(f"{where}: export: {ext} is the rendered file's own extension")
        names.append(name)
    for name in names:
        if name == RESULTS_NAME:
            raise ConfigError(f"{where}: id: '{item.id}' would write over {RESULTS_NAME}")
    return tuple(names)


def input_hash(task: Task, profile: Profile) -> str:
    """SHA-256 over what decides the item's output: its text or its files' bytes, the merged
    profile after every `set` (less the output path, which the batch chooses), its exports
    and the Mimika version. A rerun skips the item only when this is unchanged."""
    data = {k: v for k, v in profile.data.items()}
    renderer = dict(data.get("renderer") or {})
    renderer.pop("path", None)
    data["renderer"] = renderer
    digest: dict[str, Any] = {
        "version": [HASH_VERSION, __version__],
        "kind": task.kind,
        "text": task.text,
        "profile": data,
        "exports": list(task.exports),
        "render_suffix": task.render_suffix,
    }
    for key, cap in (("text_file", "max_text_bytes"), ("transcript", "max_file_bytes"), ("audio", None)):
        path = getattr(task, key)
        if path is not None:
            digest[key] = file_digest(Path(path), int(limit(cap)) if cap else None)
    blob = json.dumps(digest, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()


def file_digest(path: Path, cap: int | None) -> str:
    """SHA-256 of a regular file's bytes (at most cap + 1 of them); a word for anything else,
    so the hash still differs when the file appears. Never opens a FIFO or a device."""
    try:
        info = path.stat()
    except OSError:
        return "missing"
    if not stat.S_ISREG(info.st_mode):
        return "not a regular file"
    sha = hashlib.sha256()
    left = None if cap is None else cap + 1
    try:
        with open(path, "rb") as src:
            while left is None or left > 0:
                block = src.read(1 << 20 if left is None else min(1 << 20, left))
                if not block:
                    break
                sha.update(block)
                left = None if left is None else left - len(block)
    except OSError:
        return "unreadable"
    return sha.hexdigest()
