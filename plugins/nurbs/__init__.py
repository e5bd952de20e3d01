"""The paper's NURBS head: surface engine, head model, and the `nurbs` animator.

Registers the animator "nurbs" and the face models "head" (the default) and "ict", both the
head fitted to the ICT Face Model by tools/fit_head.py (plugins/nurbs/models/ict.npz, with
ICT's licence beside it), and "classic" (the hand-built 748-point head of the paper's
figure, plugins/nurbs/models/head.npz).
A third-party plugin adds a head the same way: register("myhead", "/path/to/head.npz")
or register("myhead", callable_returning_a_HeadModel_or_path).
"""

from __future__ import annotations

from mimika.pipeline.api import Deferred, Register, hookimpl


@hookimpl
def mimika_animators(register: Register) -> None:
    register("nurbs", Deferred(f"{__name__}.animator:NurbsAnimator"))


@hookimpl
def mimika_face_models(register: Register) -> None:
    from .model import builtin_model_paths

    for name, path in builtin_model_paths().items():
        register(name, path)
