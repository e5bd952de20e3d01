"""The paper's NURBS head: surface engine, head model, and the `nurbs` animator.

Registers the animator "nurbs" and the face model "head" (plugins/nurbs/models/head.npz).
A third-party plugin adds a head the same way: register("myhead", "/path/to/head.npz")
or register("myhead", callable_returning_a_HeadModel_or_path).
"""

from __future__ import annotations

from pipeline.hookspecs import Register, hookimpl

from .model import default_model_path


@hookimpl
def mimika_animators(register: Register) -> None:
    from .animator import NurbsAnimator

    register("nurbs", NurbsAnimator)


@hookimpl
def mimika_face_models(register: Register) -> None:
    register("head", default_model_path())
