"""One rule for a test that needs a part the machine lacks: a failure under CI, which installs
every part (tools/system_deps.sh, `make test`), and a skip anywhere else.

CI is on where the variable says so as CI services set it (`CI=true`, `1` or `yes`); `CI=false`
or an empty value is a developer's machine."""

from __future__ import annotations

import os
from typing import NoReturn

import pytest

ON_CI = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def missing(why: str, *, module: bool = False) -> NoReturn:
    """Fail under CI, skip elsewhere; `module` for a whole test module at import."""
    if ON_CI:
        pytest.fail(f"under CI every part must be here: {why}", pytrace=False)
    pytest.skip(why, allow_module_level=module)
