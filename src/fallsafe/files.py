"""Files that are whole or absent: every result fallsafe writes goes through a temporary
file beside its destination and is renamed over it only once complete, with the mode the
umask gives (not the temporary file's 0600). `read_json` reads them back with one clear
error."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def atomic_write(path: str | Path, write: Callable[[str], object]) -> None:
    """Call `write(tmp)` on a temporary path beside `path`, then rename it over `path`: a
    reader sees the old file or the whole new one, and a failed write leaves nothing."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """`data` to `path`, atomically (`atomic_write`)."""
    atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def write_json(path: str | Path, data: Any) -> None:
    """`data` as indented JSON to `path`, atomically."""
    atomic_write_bytes(path, json.dumps(data, indent=2).encode())


def read_json(path: str | Path, what: str) -> Any:
    """The JSON in `path`; a missing or unreadable file is one FallsafeError naming `what`."""
    from fallsafe.errors import FallsafeError

    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FallsafeError(f"{what}: cannot read '{path}' as JSON ({err})") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def load_torch(path: str | Path, map_location: str = "cpu") -> Any:
    """`torch.load` that runs no code from the file: tensors, plain containers and NumPy
    arrays only (PyTorch's `weights_only`, with NumPy's arrays allowed), so that loading
    someone else's policy cannot execute what a pickle carries. Raises what `torch.load`
    raises on a file that holds anything else."""
    import numpy as np
    import torch

    try:
        from numpy._core.multiarray import _reconstruct
    except ImportError:  # NumPy 1
        from numpy.core.multiarray import _reconstruct  # type: ignore[no-redef]

    kinds = (np.float32, np.float64, np.int32, np.int64, np.uint32, np.uint64, np.bool_)
    allowed = [_reconstruct, np.ndarray, np.dtype, *(type(np.dtype(k)) for k in kinds)]
    with torch.serialization.safe_globals(allowed):
        return torch.load(path, map_location=map_location, weights_only=True)
