"""Helpers shared by the command modules."""

from __future__ import annotations

from mavpost.errors import NotBuiltError


def not_built(what: str) -> NotBuiltError:
    """The error of a command whose implementation is not in this version yet."""
    return NotBuiltError(f"{what} is not available in this version of mavpost yet; "
                         "no result was written")
