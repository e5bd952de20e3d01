"""Mimika's built-in plugins; each subpackage is one entry point of group "mimika"."""

if (
    __name__ != "mimika.plugins"
):  # the checkout's folder imported by its own name, beside the installed package
    raise ImportError(f"import mimika.plugins, not {__name__} (pip install -e . makes it importable)")
