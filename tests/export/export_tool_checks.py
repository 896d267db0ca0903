"""Skip, or fail under ``CI=true``, when a tool the C export's tests need is missing."""

from __future__ import annotations

import os

import pytest


def require_tools(tools: list[str], what: str) -> None:
    """Skip (or, with ``CI=true``, fail) when one of ``tools`` is missing."""
    if tools:
        message = (f"{what} needs {', '.join(tools)} (make test installs the Cortex-M7 tools with "
                   "apt-get on Debian as root)")
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true: {message}")
        pytest.skip(message)
