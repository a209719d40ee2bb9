"""Atomic file output: a result is either absent or complete, never half-written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path`` and rename it into place.

    ``mkstemp`` creates its file as 0600; the result gets the mode an ordinary ``open`` would give it
    (0666 less the umask), so results are as readable as any other file the user writes. An ``OSError``
    of the write names ``path`` (a full disk's ``write`` names no file of its own)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        if err.filename is None:
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_error_text(err: BaseException) -> str:
    """Why ``np.load(..., allow_pickle=False)`` refused a file, for a message: numpy's own text for a
    file that is neither an NPZ nor an NPY advises unpickling it, which this package never does (a
    pickle runs code), so that case reads "not a NumPy file of arrays" instead."""
    text = str(err)
    return "not a NumPy file of arrays (NPZ or NPY)" if "pickle" in text.lower() else text


def check_free_space(directory: str | os.PathLike, needed_bytes: int, what: str) -> None:
    """Refuse (``ValueError`` naming the directory, the space needed and the space free) to start work
    whose output of ``needed_bytes`` would not fit on the disk of ``directory``: better before a chunk
    of training than after it."""
    import shutil

    free = shutil.disk_usage(directory).free
    if free < needed_bytes:
        raise ValueError(
            f"the disk of {directory} is full: {what} needs {needed_bytes / 1e6:.1f} MB and "
            f"{free / 1e6:.1f} MB are free; free some space or write elsewhere"
        )


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_figure(fig, path: str | os.PathLike, dpi: int = 130) -> Path:
    """Render a matplotlib figure to PNG and write it atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def writable_directory(path: str | os.PathLike, what: str = "output directory") -> Path:
    """``path`` as a directory this process can write into, created if absent, checked *before* any
    work, so a long computation never ends on an unwritable output. ``ValueError`` names the path, the
    problem and the fix (an existing file, a read-only parent, a permission)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path} is an existing file, not a directory; give a directory path")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"{what} {path} cannot be created ({err.strerror}); give a writable path") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path} is not writable by this user; give a writable path")
    return path


def writable_file(path: str | os.PathLike, what: str = "output file") -> Path:
    """``path`` as a file this process can (atomically) write, checked before any work: its parent
    directory is created and must be writable, and ``path`` must not be a directory."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a directory; give a file path")
    writable_directory(path.parent if str(path.parent) else Path("."), f"directory of the {what}")
    return path


def remove_stale_temporaries(directory: str | os.PathLike) -> None:
    """Delete the ``.NAME.*.tmp`` files an interrupted :func:`atomic_write_bytes` left in ``directory``
    (a kill between ``mkstemp`` and ``os.replace``); the files they were to replace are untouched."""
    for tmp in Path(directory).glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
