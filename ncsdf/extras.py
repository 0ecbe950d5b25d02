"""Optional dependencies (the pip extras of pyproject.toml): one clear error naming the extra to install."""

from __future__ import annotations

import importlib.util


class MissingExtraError(ImportError):
    """A feature was selected whose optional dependency is not installed; the message says what to install."""


def missing_extra(exc: BaseException | None) -> MissingExtraError | None:
    """The MissingExtraError behind `exc`, if any (Hydra's instantiate wraps what a factory raises)."""
    while exc is not None:
        if isinstance(exc, MissingExtraError):
            return exc
        exc = exc.__cause__
    return None


def require_extra(extra: str, modules: tuple[str, ...], feature: str) -> None:
    """Raise MissingExtraError unless one of `modules` can be imported: `feature` (e.g. `logger=tensorboard`)
    needs ncsdf's `extra`."""
    if any(importlib.util.find_spec(name) is not None for name in modules):
        return
    raise MissingExtraError(
        f"{feature} needs {' or '.join(modules)}, which is not installed; install ncsdf's {extra!r} extra: "
        f"pip install 'ncsdf[{extra}]' (from a checkout: pip install '.[{extra}]')"
    )
