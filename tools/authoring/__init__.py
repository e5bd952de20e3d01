"""Authoring the heads, offline: the classic head's construction (shaping, curves, authoring)
and the fit to the ICT Face Model (charts). Only tools/ and tests load it; the nurbs plugin
at run time needs none of it."""
