"""The explicit list of retargeters the console, the CLI, the trial runner and the bench can pick by name.

Factories import their module only when called, so listing names stays cheap. The correspondence models
come from their default files (see ``models/correspondence/defaults.py``); ``model_dir`` points at others.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from teleop_studio.models.retargeter import Retargeter, RetargetError

CORRESPONDENCE_KINDS: tuple[str, ...] = ("linear", "krr-poly2", "krr-rbf", "svr-poly2", "svr-poly3", "svr-rbf", "deep")


def _ik(model_dir: Path | None) -> Retargeter:
    from teleop_studio.models.ik_retargeter import IkRetargeter

    return IkRetargeter()


def _correspondence(kind: str) -> Callable[[Path | None], Retargeter]:
    def make(model_dir: Path | None) -> Retargeter:
        from teleop_studio.models.correspondence.retargeter import CorrespondenceRetargeter

        return CorrespondenceRetargeter.from_files(kind, model_dir)

    return make


RETARGETERS: dict[str, Callable[[Path | None], Retargeter]] = {
    "ik": _ik,
    **{kind: _correspondence(kind) for kind in CORRESPONDENCE_KINDS},
}


def make_retargeter(name: str, model_dir: Path | None = None) -> Retargeter:
    """A fresh retargeter by registry name; the error lists the valid names."""
    try:
        factory = RETARGETERS[name]
    except KeyError:
        raise RetargetError(f"unknown retargeter {name!r}; choose one of {sorted(RETARGETERS)}") from None
    return factory(model_dir)
