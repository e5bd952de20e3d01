"""The five stage kinds. A plugin subclasses one, and its nested Config says what
the profile section may contain (unknown keys are errors, with a "did you mean").

Each kind is generic over its Config, so a plugin's `self.config` keeps the plugin's own
type: `class EspeakSynthesizer(Synthesizer["EspeakSynthesizer.Config"])` with the nested
`class Config(StageConfig)`. The type argument is for type checkers only; at run time the
class attribute `Config` is what the profile loader validates a section with."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Literal, TypeVar, cast

from pydantic import BaseModel, ConfigDict, Field

from .clock import Clock
from .events import AudioChunk, Event
from .scene import Mesh, PartTopology, Scene
from .text import MarkedText
from .track import FaceTrack

if TYPE_CHECKING:
    from .plugins import Registry


class StageConfig(BaseModel):
    """Base of every stage's Config: strict, so a misspelt key is caught; no inf or NaN
    (`fps: 1e999` reads as inf, and overflowed deep inside the encoder)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Timing = Literal["exact", "estimated", "aligned", "recorded", "recognized"]
"""How a synthesizer's event times were found.
"recognized": phones recognized from the audio alone, with no text to align to (plugins/align)."""


ConfigT = TypeVar("ConfigT", bound=StageConfig)
"""A stage's own Config class, as the type of its `config`."""


@dataclass
class BuildContext:
    """What a stage may need beyond its own section: other plugins, where the profile lives."""

    registry: Registry | None = None
    base_dir: Path = field(default_factory=Path.cwd)
    """Relative paths in the profile are read from here."""
    options: dict[str, Any] = field(default_factory=dict)

    def resolve(self, path: str | Path) -> Path:
        path = Path(path).expanduser()
        return path if path.is_absolute() else self.base_dir / path

    def capability(self, kind: str, name: str) -> Any:
        """What another plugin registered as `kind` `name` (a phonemizer, an aligner, a stage
        class), from this run's registry, or the installed plugins' where it has none."""
        if self.registry is None:
            from .plugins import installed_registry

            self.registry = installed_registry()
        return self.registry.get(kind, name).factory


class Stage(ABC, Generic[ConfigT]):
    kind: ClassVar[str]
    Config: ClassVar[type[StageConfig]] = StageConfig
    """The model of this stage's profile section; a subclass's own Config is its ConfigT."""
    config: ConfigT

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        # a ClassVar cannot name a type variable, so mypy cannot see that Config is ConfigT
        self.config = config if config is not None else cast(ConfigT, self.Config())
        self.context = context or BuildContext()

    def close(self) -> None:  # most stages hold nothing to release
        """Release devices, threads and files; safe to call twice."""


class Synthesizer(Stage[ConfigT]):
    """Text in, audio chunks and timed events out, on one media timeline."""

    kind = "synthesizer"
    sample_rate: int = 22050
    alphabet: str = "espeak"
    emits: ClassVar[frozenset[str]] = frozenset({"phoneme", "word", "mark"})
    timing: Timing = "exact"
    """How the event times were found; a class default that an instance may change
    (pyttsx3's `timing: aligned`)."""

    @abstractmethod
    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        """Stream the utterance; events may come before or after the chunks they fall in."""


class Mapper(Stage[ConfigT]):
    """Timed events in, a FaceTrack out; incremental, so live events can keep arriving."""

    kind = "mapper"
    lead_in: float = 0.0
    """Seconds the face moves before the first sound it maps (its mouth leads the sound):
    an offline render starts with this much silence when the first sound comes sooner."""

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        self.track = self.new_track()

    @abstractmethod
    def new_track(self) -> FaceTrack:
        """An empty track with this mapper's channels."""

    @abstractmethod
    def feed(self, event: Event) -> None:
        """Take one event; keys may be written to the track later, once context is known."""

    def hear(self, chunk: AudioChunk) -> None:
        """Audio the face is heard with, on the events' timeline, before the events it
        sounds under are finished; a mapper that follows the voice's level reads it."""

    def finish(self, end_time: float) -> None:
        """The utterance ended at `end_time`: write what is still pending."""

    def advance(self, until: float) -> None:
        """Write time-driven keys (idle life) up to `until`; called on a schedule when live."""

    def map(self, events: Iterable[Event], end_time: float, audio: Iterable[AudioChunk] = ()) -> FaceTrack:
        for chunk in audio:
            self.hear(chunk)
        for event in events:
            self.feed(event)
        self.finish(end_time)
        self.advance(end_time)
        return self.track


class Animator(Stage[ConfigT]):
    """Pose at a time: samples the FaceTrack and produces vertex data."""

    kind = "animator"

    @abstractmethod
    def bind(self, track: FaceTrack) -> None:
        """The track to follow from now on."""

    @abstractmethod
    def topology(self) -> tuple[PartTopology, ...]:
        """Fixed for the whole run."""

    @abstractmethod
    def mesh_at(self, time: float) -> Mesh: ...


class Renderer(Stage[ConfigT]):
    kind = "renderer"
    writes_file: ClassVar[bool] = False
    """True when the Config has a `path` that `-o` sets."""

    class Config(StageConfig):
        fps: float = Field(30.0, ge=1.0, le=1000.0)
        """Frames per second, 1 to 1000 (1e-300 made a frame rate of 1/0 in the encoder)."""

    @abstractmethod
    def open(self, scene: Scene) -> None: ...

    needs_mesh: ClassVar[bool] = True
    """False: it poses the face itself (the web page tessellates on its GPU), so the live
    render loop calls draw_pose(time) and the animator tessellates nothing for it."""

    @abstractmethod
    def draw(self, mesh: Mesh, time: float) -> None: ...

    def draw_pose(self, time: float) -> None:
        """The frame at `time` without a mesh (a renderer with needs_mesh False)."""
        raise NotImplementedError(f"{type(self).__name__} draws meshes (needs_mesh)")

    def abort(self) -> None:
        """The run failed: discard partial output (never leave it under the final name)."""
        self.close()


class AudioSink(Stage[ConfigT]):
    """Plays or writes audio, and owns the clock that says which sample is heard now."""

    kind = "audio"
    clock: Clock

    @abstractmethod
    def open(self, sample_rate: int) -> None: ...

    @abstractmethod
    def write(self, chunk: AudioChunk) -> None: ...


STAGE_KINDS: dict[str, type[Stage[Any]]] = {
    "synthesizer": Synthesizer,
    "mapper": Mapper,
    "animator": Animator,
    "renderer": Renderer,
    "audio": AudioSink,
}
