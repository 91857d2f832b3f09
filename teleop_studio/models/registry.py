"""The explicit list of retargeters the console, the CLI and the bench can pick by name."""

from __future__ import annotations

from collections.abc import Callable

from teleop_studio.models.ik_retargeter import IkRetargeter
from teleop_studio.models.retargeter import Retargeter, RetargetError

RETARGETERS: dict[str, Callable[[], Retargeter]] = {
    "ik": IkRetargeter,
}


def make_retargeter(name: str) -> Retargeter:
    """A fresh retargeter by registry name; the error lists the valid names."""
    try:
        factory = RETARGETERS[name]
    except KeyError:
        raise RetargetError(f"unknown retargeter {name!r}; choose one of {sorted(RETARGETERS)}") from None
    return factory()
