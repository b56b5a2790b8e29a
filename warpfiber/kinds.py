"""Scene kinds as registered objects: what ``runner``, ``memory`` and the CLI ask of a kind, in one
place, so none of them branches on ``scene.kind``.

A :class:`SceneKind` says how to run a validated scene of its kind, how much memory it needs
(estimated before anything is allocated), whether it writes checkpoints, and which scene key a
user should lower when it does not fit. The built-in kinds (mat, dust, jet, process) register
themselves in their own modules; :func:`register` adds another (its tables must be in the schema:
``scene.schema.TABLES``/``KIND_TABLES``, see docs/architecture.md).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

#: the module of each built-in kind, imported when the kind is first asked for
BUILTIN = {"mat": "warpfiber.mat", "dust": "warpfiber.dust", "jet": "warpfiber.jet", "process": "warpfiber.process"}


@dataclass(frozen=True)
class SceneKind:
    """One scene kind.

    ``run(scene, device, progress, checkpointer, restore) -> Result``; ``estimate_bytes(scene) ->
    (device bytes, host bytes)``; ``checkpoints``: whether ``run`` takes a checkpointer and a
    restore (body boundaries, :mod:`warpfiber.checkpoint`); ``memory_key``: the scene key a run too
    big for memory is told to lower.
    """

    name: str
    run: Callable
    estimate_bytes: Callable
    checkpoints: bool = False
    memory_key: str = "domain.size_um"


_REGISTRY: dict[str, SceneKind] = {}


def register(kind: SceneKind) -> SceneKind:
    """Add (or replace) a scene kind; returns it."""
    _REGISTRY[kind.name] = kind
    return kind


def kind_of(scene_or_name) -> SceneKind:
    """The registered kind of a scene (or of a kind name)."""
    name = scene_or_name if isinstance(scene_or_name, str) else scene_or_name.kind
    if name not in _REGISTRY and name in BUILTIN:
        importlib.import_module(BUILTIN[name])  # registers itself
    try:
        return _REGISTRY[name]
    except KeyError:
        from .errors import NotAvailableError

        raise NotAvailableError(f'scene kind "{name}" is not available; kinds: {", ".join(sorted(BUILTIN))}') from None
