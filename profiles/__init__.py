"""The ready profiles, shipped as package data (imported as `mimika.profiles`) so a wheel finds them."""

if (
    __name__ != "mimika.profiles"
):  # the checkout's folder imported by its own name, beside the installed package
    raise ImportError(f"import mimika.profiles, not {__name__} (pip install -e . makes it importable)")
