"""Mimika's framework: events, stages, profiles and drivers; no OpenGL, audio or speech here."""

__version__ = "0.1.0"
