"""Warp initialization and device selection (``auto`` | ``cpu`` | ``cuda:N``)."""

from __future__ import annotations

import logging
import re

import warp as _wp

from .errors import BadInputError

# Quiet (no init banner or module-load lines on stdout, which carries --json) before anything
# initializes Warp (a ``@wp.struct`` at import time does). Warp's own warnings still show.
_wp.config.log_level = logging.WARNING
_initialized = False


def init_warp():
    """Initialize Warp once, quietly; returns the ``warp`` module."""
    global _initialized
    if not _initialized:
        _wp.init()
        _initialized = True
    return _wp


def resolve_device(device: str | None = "auto") -> str:
    """Map ``auto`` to ``cuda:0`` when a GPU is available, else ``cpu``; check that the device exists."""
    wp = init_warp()
    device = (device or "auto").strip()
    if device == "auto":
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device == "cpu":
        return "cpu"
    m = re.fullmatch(r"cuda(?::(\d+))?", device)
    if not m:
        raise BadInputError(f'unknown device "{device}"; allowed: auto, cpu, cuda:N', key="--device")
    idx = int(m.group(1) or 0)
    n = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    if idx >= n:
        have = ", ".join(["cpu"] + [f"cuda:{i}" for i in range(n)])
        raise BadInputError(f'device "{device}" does not exist on this machine; available: {have}',
                            key="--device")
    return f"cuda:{idx}"


def device_name(device: str) -> str:
    """A readable name, e.g. ``cuda:0 (NVIDIA H100 80GB HBM3)`` or ``cpu``."""
    wp = init_warp()
    d = wp.get_device(device)
    return f"{device} ({d.name})" if d.is_cuda else "cpu"


def load_kernels(device: str, *kernels) -> None:
    """Compile and load the Warp modules of ``kernels`` on ``device`` now: a graph capture must not
    compile (it is captured with ``force_module_load=False``)."""
    wp = init_warp()
    for m in dict.fromkeys(k.module for k in kernels):
        wp.load_module(m, device=device)
