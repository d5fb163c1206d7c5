"""Atomic file writes, and a JSON reader that names the file, shared by every layer (envs, grouping, scripts).

A write goes to a temporary file in the destination folder, then ``os.replace``: a crash or a
bad input never leaves a half-written file. Files get the usual permissions (0666 less the
umask), like ``open(path, "w")`` would give them.
"""
from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "atomic_savez", "check_output_path",
           "parse_key_values", "read_json"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_output_path(path: str | os.PathLike, *, flag: str = "--out", folder_must_exist: bool = False) -> Path:
    """Check, before any work, that ``path`` can be written as a file; one-line errors name it.

    ``IsADirectoryError`` if ``path`` is a folder, ``NotADirectoryError`` if a part of its
    folder is a file, and with ``folder_must_exist`` ``FileNotFoundError`` if its folder does
    not exist (else the write creates it)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{flag} {path}: is a folder; give the path of the file to write")
    for folder in (path.parent, *path.parent.parents):
        if folder.exists():
            if not folder.is_dir():
                raise NotADirectoryError(f"{flag} {path}: {folder} is a file, not a folder")
            break
    if folder_must_exist and not path.parent.is_dir():
        raise FileNotFoundError(f"{flag} {path}: folder {path.parent} does not exist")
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; creates the parent folder."""
    path = check_output_path(path, flag="cannot write")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def read_json(path: str | os.PathLike, error: type[Exception] = ValueError) -> Any:
    """The JSON in ``path``; a missing file, invalid JSON or a binary file raise ``error`` with a
    message that names the file (and the line and column of a syntax error)."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise error(f"{path}: not valid JSON ({err.msg} at line {err.lineno} column {err.colno})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text JSON file") from None


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Serialise first (so a bad object leaves no file), then write atomically."""
    text = json.dumps(obj, indent=2, default=_json_default) + "\n"
    return atomic_write_text(path, text)


def atomic_savez(path: str | os.PathLike, **arrays: Any) -> Path:
    """``np.savez_compressed`` to ``path`` atomically (``path`` should end in ``.npz``)."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())




def parse_key_values(items: list[str] | tuple[str, ...], flag: str = "--env-kwarg") -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` (a command line's keyword flags) → a dict; VALUE is read as JSON
    when it parses (``true``, ``3``, ``[0.1, 0.2]``), else kept as a string."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE with KEY a keyword name")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out
