"""The one way a key names a torch device: ``cpu``, ``cuda`` or ``auto``.

``train.device``, the evaluate and baselines apps' ``device`` and ``infer.device`` all take these
names; :func:`resolve_device` turns one into a ``torch.device`` and refuses one this machine lacks,
before any work. Code that builds or steps the engine, the glimpse or the network does so inside
:func:`on_device`, so that every tensor they make is made on the device.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Mapping
from typing import Any

import torch

from cogmodel.config import DEVICES
from cogmodel.schema import ConfigError

CPU = torch.device("cpu")


def resolve_device(name: str, key: str = "device") -> torch.device:
    """The device that config key ``key`` = ``name`` names; a ConfigError naming the key, the value
    and what is allowed for an unknown name or a device this machine does not have."""
    if name not in DEVICES:
        raise ConfigError(f"config key '{key}' = {name!r} is invalid: allowed one of {list(DEVICES)}")
    if name == "auto":
        return torch.device("cuda") if torch.cuda.is_available() else CPU
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            f"config key '{key}' = 'cuda' is invalid on this machine: torch sees no CUDA device "
            f"(torch {torch.__version__}); allowed 'cpu', or 'auto' (cuda where there is one, else cpu)"
        )
    return torch.device(name)


def on_device(device: torch.device | str | None) -> contextlib.AbstractContextManager:
    """A block in which torch's factory functions (zeros, arange, tensor, ...) make their tensors
    on ``device``. On the CPU it is a no-op context: the torch function mode that a ``torch.device``
    context installs costs every torch call some microseconds, which the CPU path, its speed and
    its bit-exact results, never pays."""
    if device is None or torch.device(device).type == "cpu":
        return contextlib.nullcontext()
    return torch.device(device)


def device_method(method: Callable) -> Callable:
    """A method that runs inside :func:`on_device` of its object's ``device`` attribute."""

    @functools.wraps(method)
    def run(self, *args, **kwargs):
        if self.device.type == "cpu":  # the common case, without a context's cost
            return method(self, *args, **kwargs)
        with torch.device(self.device):
            return method(self, *args, **kwargs)

    return run


def to_cpu(obj: Any) -> Any:
    """``obj`` with every tensor in it (through dicts, lists and tuples) copied to the CPU: what a
    checkpoint, ``model.pt``, a Parquet table or JSON is written from, so that a machine without
    the training's device reads it. CPU tensors are returned as they are (no copy)."""
    if isinstance(obj, torch.Tensor):
        return obj.cpu()
    if isinstance(obj, Mapping):
        return type(obj)((k, to_cpu(v)) for k, v in obj.items()) if isinstance(obj, dict) else obj
    if isinstance(obj, (list, tuple)) and not hasattr(obj, "_fields"):
        return type(obj)(to_cpu(v) for v in obj)
    return obj
