"""What one plugin offers others beyond the stages, asked for through the registry.

A plugin registers a capability under its kind (`mimika_phonemizers`, `mimika_aligners`,
`mimika_recognizers`, `mimika_shadings`, `mimika_pages`) and another asks `context.capability("phonemizer",
"espeak")` for it, so neither imports the other and a third-party plugin can offer the same.
A stage can be one too: an animator that is a `GpuFace` serves the web renderer. These
protocols are the contract.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from collections.abc import Mapping

    import numpy as np

    from .events import Event
    from .scene import Mesh, PartTopology
    from .text import MarkedText
    from .view import LightsConfig, ViewConfig


class Phonemizer(Protocol):
    """Text to phonemes, as a synthesizer of that voice would say them."""

    def has_voice(self, voice: str) -> bool:
        """Whether `voice` names one of its voices."""
        ...

    def phonemes(self, text: str, voice: str, ipa: bool = False) -> list[str]:
        """One string per clause: its words separated by spaces, a word's phonemes by '|'.
        ConfigError for an unknown voice."""
        ...


class Aligned(Protocol):
    events: tuple[Event, ...]
    """Phonemes tiling the audio, and words with their character spans."""
    confidence: float
    method: str


class Aligner(Protocol):
    """Phoneme and word times of a recording of known text."""

    def __call__(self, samples: np.ndarray, rate: int, text: MarkedText, voice: str) -> Aligned: ...


class Recognizer(Protocol):
    """The words of a recording (16 kHz mono float32): one utterance or a few."""

    def __call__(self, samples: np.ndarray, rate: int = 16000) -> str: ...


class Shading(Protocol):
    """A renderer's shading, for renderers elsewhere that draw the head the same way."""

    def sources(self) -> dict[str, str]:
        """Its shader sources by name (GLSL 3.30 for the GL renderers')."""
        ...

    def light_uniforms(self, lights: LightsConfig) -> dict[str, float | tuple[float, ...]]:
        """The uniforms its shaders take for these lights."""
        ...

    def bake_occlusion(
        self, parts: tuple[PartTopology, ...], mesh: Mesh, view: ViewConfig
    ) -> list[np.ndarray]:
        """Per-vertex ambient occlusion, (N,) float32 per part, from the pose `mesh`."""
        ...


@runtime_checkable
class GpuFace(Protocol):
    """An animator that hands its face to a renderer that poses and tessellates it on the GPU
    (the web page): the model once, then a few numbers per frame that pose it linearly."""

    def gpu_model(self, view: dict[str, Any], occlusion: list[np.ndarray] | None) -> bytes:
        """The model as the page reads it (format "mimika-web-model"), with `view` (camera,
        lights as uniforms, background) in its header and per-vertex `occlusion` where given."""
        ...

    def gpu_frame(self, weights: dict[str, float]) -> np.ndarray:
        """The frame's numbers (float32) for the track's channel weights at one time."""
        ...

    def weights_at(self, time: float) -> dict[str, float]:
        """The track's channel weights at `time`, as the animator poses them."""
        ...


@runtime_checkable
class LookChoice(Protocol):
    """An animator that can be dressed otherwise (the web page's identity and hair pickers).
    Every look of one model is posed by the same frame numbers, so each viewer may draw its
    own while one animator drives them all."""

    def look_options(self) -> dict[str, list[str]]:
        """Each choice (such as "identity", "hair") and the values it takes."""
        ...

    def current_look(self) -> dict[str, str]:
        """The value of each choice this animator is dressed in."""
        ...

    def dressed(self, look: Mapping[str, str]) -> GpuFace:
        """Another animator of the same model in `look` (choices it does not name as now)."""
        ...


def check_look(options: Mapping[str, list[str]], look: Mapping[str, str]) -> None:
    """A one-line ConfigError where `look` names a choice or a value that `options` (a
    LookChoice's look_options()) does not offer."""
    from .errors import ConfigError

    for name, value in look.items():
        if name not in options:
            offered = ", ".join(options) or "nothing"
            raise ConfigError(f"look: no choice {name[:40]!r} here (offered: {offered})")
        if value not in options[name]:
            raise ConfigError(
                f"look {name}: {value[:40]!r} is not offered (offered: {', '.join(options[name])})"
            )


@runtime_checkable
class VoiceChoice(Protocol):
    """A synthesizer whose voice can change between utterances (the web page's voice picker)."""

    def voice_names(self) -> list[str]:
        """The voices it offers, as its `voice:` option takes them."""
        ...

    def current_voice(self) -> str: ...

    def use_voice(self, name: str) -> None:
        """Speak the utterances to come in `name`; a one-line ConfigError where it has none."""
        ...


@runtime_checkable
class ScreenDetail(Protocol):
    """An animator that fits its triangles to the picture: told how large a pixel is at the
    face before its topology is asked for, it draws no detail smaller than the screen shows."""

    def set_pixel_size(self, metres: float) -> None: ...


class Page(Protocol):
    """A page the assistant's server serves beside its protocol, and its viewers."""

    def start(self, loop: Any) -> None: ...
    def is_page_request(self, request: Any) -> bool: ...
    def page_origin(self, origin: str | None, request: Any) -> bool: ...
    def http(self, request: Any, refused: Any, allowed_origin: str | None = None) -> Any: ...
    def watch(self, connection: Any) -> None: ...
    def forget(self, connection: Any) -> None: ...
