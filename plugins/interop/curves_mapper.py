"""The `arkit-curves` mapper: the face from recorded ARKit curves, not from phonemes.

It reads a Live Link Face CSV or MediaPipe blendshapes file and writes each ARKit channel
(ICT's names: `jawOpen`, `eyeBlink_L` ...) as keys at the file's own frame times; the
fitted head (`animator.model: ict`) poses from them directly. The synthesizer's events
are ignored: the curves already hold the speech and the blinks. The classic head has no
ARKit targets and stays neutral.
"""

from __future__ import annotations

from pydantic import Field

from mimika.pipeline.api import BuildContext, Event, FaceTrack, Mapper, StageConfig

from .arkit import ICT_CHANNELS, Curves
from .curves import CurvesFormat, load_curves


class ArkitCurvesMapper(Mapper["ArkitCurvesMapper.Config"]):
    class Config(StageConfig):
        path: str
        """The curves file: Live Link Face .csv, or MediaPipe blendshapes .json/.jsonl."""
        format: CurvesFormat = "auto"
        """livelink, mediapipe, or auto (by the extension)."""
        fps: float | None = Field(None, gt=0.0, le=1000.0)
        """A Live Link take's frame rate (its CSV does not say; guessed from the frame numbers)."""

    def __init__(
        self, config: ArkitCurvesMapper.Config | None = None, context: BuildContext | None = None
    ) -> None:
        self.curves: Curves | None = None
        super().__init__(config, context)

    @property
    def duration(self) -> float:
        return self._curves().duration

    def _curves(self) -> Curves:
        if self.curves is None:
            cfg = self.config
            self.curves = load_curves(self.context.resolve(cfg.path), cfg.format, cfg.fps)
        return self.curves

    def new_track(self) -> FaceTrack:
        """A track of the 53 ARKit channels, already holding the whole take."""
        curves = self._curves()
        track = FaceTrack(ICT_CHANNELS)
        for channel, values in curves.weights.items():
            track.add_keys(channel, curves.times, values)
        track.finished = True
        return track

    def feed(self, event: Event) -> None:
        """Events do not move the face: the curves do."""
