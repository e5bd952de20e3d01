"""Mimika's framework: events, stages, profiles and drivers; no OpenGL, audio or speech here."""

__version__ = "0.1.0"

if (
    __name__ != "mimika.pipeline"
):  # the checkout's folder imported by its own name, beside the installed package
    raise ImportError(f"import mimika.pipeline, not {__name__} (pip install -e . makes it importable)")
