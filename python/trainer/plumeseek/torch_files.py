"""The .pt files plumeseek writes (policy.pt, checkpoint.pt): tensors and plain Python data only,
written whole, and read back with torch.load's weights_only unpickler, which builds tensors,
containers, numbers and strings and calls nothing else: a file from someone else never runs code.

Fields reads what a file holds, each field checked for its type and range before anything is
built from it; a missing or wrong one is a ValueError naming the file, the field and the value.
"""

from __future__ import annotations

import math
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import torch

# Checkpoints written by plumeseek 0.1.0 hold one numpy array (the revisit counts). numpy's array
# constructor and dtype only build arrays, of types that are themselves loaded under these rules,
# so they are allowed, under the names numpy 1 and numpy 2 pickle them by.
try:
    from numpy._core.multiarray import _reconstruct
except ImportError:  # numpy 1
    from numpy.core.multiarray import _reconstruct
NUMPY_ARRAY_GLOBALS = [
    (np.ndarray, "numpy.ndarray"),
    (np.dtype, "numpy.dtype"),
    (_reconstruct, "numpy._core.multiarray._reconstruct"),
    (_reconstruct, "numpy.core.multiarray._reconstruct"),
    *(type(np.dtype(code)) for code in "?bBhHiIlLqQefd"),
]  # the numeric dtypes' classes (numpy.dtypes)
ALLOWED_NAMES = {
    name for name in (g[1] if isinstance(g, tuple) else f"{g.__module__}.{g.__qualname__}" for g in NUMPY_ARRAY_GLOBALS)
}


def storable(value):
    """`value` with every numpy array a tensor and every numpy scalar a Python number, so that
    the file loads under weights_only."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {key: storable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(storable(item) for item in value)
    return value


def save(value, path: str | os.PathLike) -> None:
    """torch.save through a temporary file: a crash mid-write never leaves a truncated file."""
    tmp = Path(f"{os.fspath(path)}.tmp")
    torch.save(storable(value), tmp)
    os.replace(tmp, path)


def load(path: str | os.PathLike, what: str):
    """The data in a .pt file, loaded without running any code; a file that is damaged, not a
    torch file, or holds anything but tensors and plain data is a ValueError naming it."""
    path = os.fspath(path)
    try:
        with torch.serialization.safe_globals(NUMPY_ARRAY_GLOBALS):
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        # torch.save writes a zip archive; torch releases word the error for other bytes differently.
        if not zipfile.is_zipfile(path):
            raise ValueError(f"{path!r} is unreadable as a {what}: not a file written by torch.save") from None
        try:
            names = [name for name in torch.serialization.get_unsafe_globals_in_checkpoint(path) if name not in ALLOWED_NAMES]
        except Exception:
            names = []
        held = f" ({', '.join(names)})" if names else ""
        raise ValueError(
            f"{path!r} is refused: it holds Python objects{held} beyond the tensors and plain data of a "
            f"{what}; nothing in it was run"
        ) from None
    except Exception as error:  # truncated, empty, or not a zip archive
        reason = str(error).split(". ")[0] or type(error).__name__
        raise ValueError(f"{path!r} is truncated or unreadable as a {what} ({reason})") from None


MISSING = object()


def describe(value) -> str:
    """A value for a one-line message: tensors and arrays by dtype and shape, the rest by repr,
    on one line and at most 80 characters."""
    if isinstance(value, (torch.Tensor, np.ndarray)):
        return f"a {value.dtype} {type(value).__name__} of shape {tuple(value.shape)}"
    text = " ".join(repr(value).split())
    return text if len(text) <= 80 else text[:77] + "..."


class Fields:
    """A dict loaded from a file, read field by field: `where` names the file, `prefix` the
    path of this dict inside it."""

    def __init__(self, data, where: str, prefix: str = "", known: set | None = None):
        self.where, self.prefix = where, prefix
        if not isinstance(data, dict):
            raise self.error("", data, "must be a dict")
        if known is not None and (unknown := sorted(map(str, set(data) - known))):
            raise ValueError(f"{where}: {self.name(unknown[0])} is not a field it can hold (unknown: {unknown})")
        self.data = data

    def name(self, key: str) -> str:
        return f"field {self.prefix + key if key else self.prefix.rstrip('.') or '(the whole file)'!r}"

    def error(self, key: str, value, reason: str) -> ValueError:
        return ValueError(f"{self.where}: {self.name(key)} {reason}, got {describe(value)}")

    def invalid(self, key: str, reason: str) -> ValueError:
        return ValueError(f"{self.where}: {self.name(key)} {reason}")

    def raw(self, key: str, default=MISSING):
        if key not in self.data:
            if default is MISSING:
                raise ValueError(f"{self.where}: {self.name(key)} is missing")
            return default
        return self.data[key]

    def sub(self, key: str, known: set | None = None, default=MISSING) -> Fields:
        value = self.raw(key, default)
        return Fields(value, self.where, f"{self.prefix}{key}.", known)

    def integer(self, key: str, low: int | None = None, high: int | None = None, default=MISSING) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "must be an integer")
        if (low is not None and value < low) or (high is not None and value > high):
            raise self.error(
                key, value, f"must be in {low if low is not None else '-inf'}..{high if high is not None else 'inf'}"
            )
        return value

    def number(self, key: str, low: float | None = None, default=MISSING, allow_nan: bool = False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, value, "must be a number")
        if math.isnan(value) and allow_nan:
            return float(value)
        if not math.isfinite(value) or (low is not None and value < low):
            raise self.error(key, value, "must be a finite number" + (f" >= {low}" if low is not None else ""))
        return float(value)

    def text(self, key: str, choices=None, default=MISSING) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.error(key, value, f"must be one of {tuple(choices)}" if choices is not None else "must be a string")
        return value

    def flag(self, key: str, default=MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "must be true or false")
        return value

    def tensor(self, key: str, shape: tuple, dtype: torch.dtype, finite: bool = True) -> torch.Tensor:
        """A tensor of this shape (None: any length on that axis) and dtype; float ones finite."""
        value = self.raw(key)
        if not isinstance(value, torch.Tensor):
            raise self.error(key, value, "must be a tensor")
        if value.dtype != dtype or value.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, value.shape)):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ValueError(
                f"{self.where}: {self.name(key)} must be a {dtype} tensor of shape {want}, got a {value.dtype} tensor of shape {tuple(value.shape)}"
            )
        if finite and value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise ValueError(f"{self.where}: {self.name(key)} holds values that are not finite (NaN or infinite)")
        return value

    def tensors(self, key: str, shapes: list, dtype: torch.dtype) -> list:
        """One tensor per shape, as WorldMixture.joined_state writes them: the tensor itself for
        one shape, a list of as many tensors for several."""
        if len(shapes) == 1:
            return [self.tensor(key, shapes[0], dtype)]
        value = self.raw(key)
        if not (isinstance(value, (list, tuple)) and len(value) == len(shapes)):
            raise self.error(key, value, f"must be a list of {len(shapes)} tensors, one per world")
        items = Fields({str(i): v for i, v in enumerate(value)}, self.where, f"{self.prefix}{key}.")
        return [items.tensor(str(i), shape, dtype) for i, shape in enumerate(shapes)]

    def buffers(self, mine: dict, owner: str, rows: int | None = None) -> dict:
        """The numpy buffers `mine` ({name: array, or None where the owner keeps none}) as this
        dict holds them: each a tensor of the buffer's dtype and shape (its first axis `rows`
        long, where given), returned as numpy arrays; one the owner keeps none of must be absent."""
        arrays = {}
        for name, array in mine.items():
            if array is None:
                if name in self.data:
                    raise self.invalid(name, f"is not kept by {owner}")
                continue
            shape = array.shape if rows is None else (rows, *array.shape[1:])
            arrays[name] = self.tensor(name, shape, torch.from_numpy(array[:0]).dtype).numpy()
        return arrays

    def state_dict(self, key: str, expected: dict, network: str = "this network") -> dict:
        """A module's state_dict with exactly the names, shapes and dtypes of `expected`, the
        state_dict of `network`."""
        saved = self.sub(key)
        names = set(saved.data)
        if names != set(expected):
            missing, extra = sorted(set(expected) - names), sorted(map(str, names - set(expected)))
            raise ValueError(
                f"{self.where}: {self.name(key)} does not hold the weights of {network} "
                f"(missing {missing[:3]}{'...' if len(missing) > 3 else ''}, unexpected {extra[:3]}{'...' if len(extra) > 3 else ''})"
            )
        try:
            return {name: saved.tensor(name, tuple(value.shape), value.dtype) for name, value in expected.items()}
        except ValueError as error:
            raise ValueError(f"{error} (the weights of {network})") from None
