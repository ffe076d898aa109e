"""Results computed once per machine and kept on disk (the design tables of a configuration).

Some constants of the pipeline come from SciPy (filter design, matrix exponentials, the
observer's Riccati equation, root finding over the contact modes) or from slow loops (the
large-deflection table). They depend only on a few numbers of the configuration, so they
are computed the first time and then read back: a small ``beaksense estimate`` neither
imports SciPy nor repeats the work.

Each result lives in one file of :func:`cache_directory`, named by a hash of everything
that determines it: the table's name and format version, the package version, the
exact inputs (floats by their bits, arrays by their dtype, shape and bytes) and the
source code that computes it (a hash of the module that defines the build function, of
the beam model package ``beaksense.model`` and of ``beaksense.config``), so that an edited
formula never reads a table its old code made. The file is a
one-line JSON header (the full key, each array's name, dtype and shape, the SHA-256 of the
data) and the arrays' raw bytes: no pickle, and no ``zipfile`` import as ``.npz`` would
need. A file of another key, a truncated or garbled file, or one that does not decode is
ignored and rebuilt. A file is written under a temporary name and renamed into place
(atomic on one file system), so concurrent writers leave one whole file, never a torn one.
An unwritable cache only costs the rebuild.

A result read back is bit-identical to a fresh one: floats are stored as float64, and a
fresh result is returned through the same decoding as a stored one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from beaksense import __version__

if TYPE_CHECKING:
    from numpy.typing import NDArray

T = TypeVar("T")

#: Layout of the cache files (header, hash); part of every key.
CACHE_FORMAT = 1

#: Array kinds a cache file may hold (booleans, integers, floats).
_KINDS = "biuf"


def cache_directory() -> Path:
    """Where cached results are kept: ``$BEAKSENSE_CACHE_DIR``, else ``~/.cache/beaksense``."""
    env = os.environ.get("BEAKSENSE_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "beaksense"


def _token(value: Any) -> Any:
    """A hashable, exact stand-in for one input: floats by their hex form (every bit, −0.0
    apart from 0.0), arrays by dtype, shape and a hash of their bytes."""
    if isinstance(value, (bool, np.bool_)):
        return ("bool", bool(value))
    if isinstance(value, (int, np.integer)):
        return ("int", int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return ("float", v.hex() if math.isfinite(v) else repr(v))
    if isinstance(value, str):
        return ("str", value)
    if value is None:
        return ("none",)
    if isinstance(value, np.ndarray):
        a = np.asarray(value, order="C")
        return ("array", a.dtype.str, a.shape, hashlib.sha256(a.tobytes()).hexdigest())
    if isinstance(value, (tuple, list)):
        return ("seq", tuple(_token(v) for v in value))
    raise TypeError(f"cannot key a cached result on a {type(value).__name__}")


_PACKAGE = Path(__file__).resolve().parent
#: The source that computes cached results (every module that calls :func:`cached`, the
#: beam model they build on, the configuration and this file): an edit of any of them is a
#: new key.
SOURCE_FILES: tuple[str, ...] = (
    "model/*.py",
    "config/*.py",
    "cache.py",
    "estimation/observer.py",
    "estimation/large_deflection.py",
    "estimation/large_deflection_build.py",
)
_SOURCE_DIGEST: list[str] = []


def source_digest() -> str:
    """SHA-256 of the files of :data:`SOURCE_FILES` (computed once per process); a file
    that cannot be read (a frozen install) counts by its name alone."""
    if not _SOURCE_DIGEST:
        digest = hashlib.sha256()
        for path in sorted({p for pattern in SOURCE_FILES for p in _PACKAGE.glob(pattern)}):
            digest.update(path.relative_to(_PACKAGE).as_posix().encode())
            with contextlib.suppress(OSError):
                digest.update(hashlib.sha256(path.read_bytes()).digest())
        _SOURCE_DIGEST.append(digest.hexdigest())
    return _SOURCE_DIGEST[0]


def cache_key(name: str, version: int, inputs: tuple[Any, ...]) -> str:
    """The full key (a SHA-256 hex digest) of the result ``name`` at format ``version`` for
    ``inputs``, with the package version, :data:`CACHE_FORMAT` and the digest of the
    source that computes it (:func:`source_digest`)."""
    parts = (CACHE_FORMAT, __version__, source_digest(), name, int(version), _token(inputs))
    return hashlib.sha256(repr(parts).encode()).hexdigest()


def cache_path(name: str, version: int, inputs: tuple[Any, ...]) -> Path:
    """The file of that result in :func:`cache_directory`."""
    return _path(name, cache_key(name, version, inputs))


def _path(name: str, key: str) -> Path:
    return cache_directory() / f"{name}-{key[:24]}.arrays"


def read_arrays(path: Path, key: str) -> dict[str, NDArray[Any]] | None:
    """The arrays of a cache file whose stored key is ``key``; None for a missing,
    unreadable, truncated, corrupt or foreign file."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    end = data.find(b"\n")
    if end < 0:
        return None
    try:
        header = json.loads(data[:end])
        if header["key"] != key:
            return None
        payload = memoryview(data)[end + 1 :]
        if hashlib.sha256(payload).hexdigest() != header["sha256"]:
            return None
        out, offset = {}, 0
        for name, dtype, shape in header["arrays"]:
            dt = np.dtype(dtype)
            if dt.kind not in _KINDS or not all(type(d) is int and d >= 0 for d in shape):
                return None
            count = math.prod(shape)
            a = np.frombuffer(payload, dtype=dt, count=count, offset=offset)
            out[str(name)] = a.reshape(tuple(shape)).copy()
            offset += count * dt.itemsize
        return out if offset == len(payload) else None
    except (ValueError, TypeError, KeyError, IndexError):  # (json's errors are ValueErrors)
        return None


def write_arrays(path: Path, key: str, arrays: Mapping[str, NDArray[Any]]) -> bool:
    """Write ``arrays`` and ``key`` to ``path`` atomically (a temporary file in the same
    directory, then a rename); False if the cache cannot be written."""
    blobs = {k: np.asarray(v, order="C") for k, v in arrays.items()}
    if any(a.dtype.kind not in _KINDS for a in blobs.values()):
        raise TypeError("a cache file holds boolean, integer and float arrays only")
    payload = b"".join(a.tobytes() for a in blobs.values())
    header = {
        "key": key,
        "arrays": [[k, a.dtype.str, list(a.shape)] for k, a in blobs.items()],
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # a name of this writer's own ("x": never another's file)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}-{os.urandom(6).hex()}.tmp")
        with open(tmp, "xb") as f:
            f.write(json.dumps(header, separators=(",", ":")).encode() + b"\n" + payload)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        return False


def float_array(a: NDArray[Any], shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``a`` if it is a float64 array of ``shape``, else ValueError (for a ``decode``: a
    stored file of another layout is then rebuilt)."""
    if a.dtype != np.float64 or a.shape != shape:
        raise ValueError(f"cached array of {a.dtype} {a.shape}, expected float64 {shape}")
    return a


def cached(
    name: str,
    version: int,
    inputs: tuple[Any, ...],
    build: Callable[[], Mapping[str, NDArray[Any]]],
    decode: Callable[[Mapping[str, NDArray[Any]]], T],
) -> T:
    """``decode(build())``, with ``build()``'s arrays kept on disk under the key of
    (``name``, ``version``, ``inputs``).

    Parameters
    ----------
    name : str
        The result's name (also the file's prefix).
    version : int
        Its format version: bump it whenever the stored layout changes (an edit of the
        source that computes it changes the key by itself).
    inputs : tuple
        Everything ``build`` depends on: floats, ints, strings, arrays, nested tuples.
    build : callable
        Computes the result as named NumPy arrays.
    decode : callable
        Turns the arrays into the result; a stored file it cannot decode (KeyError,
        ValueError, TypeError, IndexError) is rebuilt.
    """
    key = cache_key(name, version, inputs)
    path = _path(name, key)
    stored = read_arrays(path, key)
    if stored is not None:
        try:
            return decode(stored)
        except (KeyError, ValueError, TypeError, IndexError):
            pass
    fresh = {k: np.asarray(v) for k, v in build().items()}
    write_arrays(path, key, fresh)
    return decode(fresh)


__all__ = [
    "CACHE_FORMAT",
    "cache_directory",
    "cache_key",
    "cache_path",
    "cached",
    "float_array",
    "read_arrays",
    "write_arrays",
]
