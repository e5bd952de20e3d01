"""The page's model in another look (`/model.bin?identity=seed 3&hair=long`, the Face and Hair
pickers): another animator of the profile's model, dressed so, exported as the profile's is.

One frame stream poses every look (pipeline/capabilities.py, LookChoice), so a look is only
another model file. Building one takes seconds (a new identity's set-up, the occlusion
bake), so it runs in a thread of its own, one at a time, while the server streams on; the
MAX_LOOKS asked for most recently are kept. A request waits for its build at most
LOOK_WAIT_S (the WebSocket server gives a request 10 s in all) and is otherwise answered
"busy, retry", the build going on for the next ask.
"""

from __future__ import annotations

import asyncio
import logging
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from urllib.parse import parse_qs, urlsplit

from mimika.pipeline.api import GpuFace, LookChoice, check_look

from .site import PageFile, page_file

log = logging.getLogger(__name__)

MAX_LOOKS = 8
"""Models of other looks kept built (about 1.4 MB each), the one asked for longest ago first out."""
LOOK_WAIT_S = 7.0


class LookBusy(Exception):
    """The look is still being built: ask again shortly."""


class LookModels:
    """The models of the looks `animator` offers, built by `export` (the page's exporter)."""

    def __init__(self, animator: LookChoice, export: Callable[[GpuFace], bytes]) -> None:
        self.animator, self.export = animator, export
        self.options = animator.look_options()
        self.current = animator.current_look()
        self._models: OrderedDict[tuple[tuple[str, str], ...], asyncio.Future[PageFile]] = OrderedDict()
        self._builder = ThreadPoolExecutor(1, thread_name_prefix="mimika-look")

    def offer(self) -> dict[str, object]:
        """For `ready`: the choices and the look the profile's model is in."""
        return {"looks": self.options, "look": self.current}

    def asked(self, target: str) -> dict[str, str] | None:
        """The whole look a model request asks for; None for the profile's own (no look asked
        for, or the one it is in); a one-line ConfigError for a look not offered."""
        split = urlsplit(target)
        if split.path != "/model.bin":
            return None
        query = parse_qs(split.query)
        asked = {name: values[-1] for name, values in query.items() if name in self.options}
        check_look(self.options, asked)
        look = {**self.current, **asked}
        return None if look == self.current else look

    async def model(self, look: dict[str, str]) -> PageFile:
        """The model in `look`, built once; LookBusy while its build takes longer than a
        request may wait."""
        key = tuple(sorted(look.items()))
        future = self._models.get(key)
        if future is None:
            future = asyncio.get_running_loop().run_in_executor(self._builder, self._build, look)
            future.add_done_callback(partial(self._forget_failed, key))
            self._models[key] = future
            while len(self._models) > MAX_LOOKS:
                self._models.popitem(last=False)
        self._models.move_to_end(key)
        try:
            return await asyncio.wait_for(asyncio.shield(future), LOOK_WAIT_S)
        except TimeoutError:
            raise LookBusy from None

    def close(self) -> None:
        self._builder.shutdown(wait=False, cancel_futures=True)

    def _build(self, look: dict[str, str]) -> PageFile:
        model = self.export(self.animator.dressed(look))
        log.info("web: built the model in look %s (%d bytes)", look, len(model))
        return page_file(model, "application/octet-stream")

    def _forget_failed(self, key: tuple[tuple[str, str], ...], done: asyncio.Future[PageFile]) -> None:
        """A failed build is logged once and dropped, so the next ask builds it again."""
        if done.cancelled() or done.exception() is None:
            return
        log.error("web: could not build the model in look %s: %s", dict(key), done.exception())
        if self._models.get(key) is done:
            del self._models[key]
