"""Files: atomic writes and bounded reads of JSON documents (docs/design.md "Files").

:func:`atomic_write_bytes` is the one atomic-write helper of the package; a
document is read only up to ``MAX_FILE_BYTES``, and any fault of the file is
one :class:`~swarmevo.errors.GenomeFormatError` line naming it.
"""

from __future__ import annotations

import functools
import json
import os
import re
import tempfile
import threading
from pathlib import Path
from typing import Any

from swarmevo.errors import GenomeFormatError

__all__ = ["MAX_FILE_BYTES", "TMP_MARK", "atomic_write_bytes", "parse_json", "read_document",
           "save_figure", "write_json"]

MAX_FILE_BYTES = 256 << 20  # a genome or population file (256 MiB; real ones are < 10 MB)


def _fail(where: str, message: str) -> GenomeFormatError:
    return GenomeFormatError(f"{where}: {message}" if where else message)


TMP_MARK = ".tmp-"  # in the name of every temporary file of an atomic write
_umask_lock = threading.Lock()


@functools.cache
def _umask() -> int:
    """The process umask, read once, when the first file is written.

    ``os.umask`` can only be read by setting it, which would change it for a
    moment for every thread of the process; Linux shows it in
    ``/proc/self/status``, which is read instead. Elsewhere it is set and put
    back once, under a lock, at the first write (never at import).
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            found = re.search(r"^Umask:\s*([0-7]+)", fh.read(), re.MULTILINE)
        if found:
            return int(found.group(1), 8)
    except OSError:
        pass
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _replace(src: str, dst: Path) -> None:
    """The commit point of every write (a seam the kill-during-write test uses)."""
    os.replace(src, dst)


def _sync_dir(folder: Path) -> None:
    # The rename itself survives a power cut only once the folder is on disk.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # not possible everywhere (Windows): the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` so that ``path`` is either the old file or the new one.

    A temporary file in the same folder (name ``.<name>.tmp-XXXX``), flushed
    to disk, then renamed over the target (``os.replace`` is atomic on POSIX
    and Windows) and the folder synced. Parent folders are made. The file gets
    the usual umask permissions, not mkstemp's private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TMP_MARK}", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        _replace(tmp, path)
        _sync_dir(path.parent)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_json(path: str | os.PathLike, data: Any) -> None:
    atomic_write_bytes(path, json.dumps(data, allow_nan=False, separators=(",", ":"))
                       .encode("utf-8"))


def parse_json(text: str, where: str) -> Any:
    """``json.loads`` that fails only with ``GenomeFormatError`` (truncation, bad
    syntax, nesting deeper than the formats have, integers too long to read)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise _fail(where, f"not valid JSON (truncated?): {e}") from None
    except MemoryError:
        raise _fail(where, "too large to load") from None
    except RecursionError:
        raise _fail(where, "JSON nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise _fail(where, f"not readable JSON: {e}") from None


def read_document(path: str | os.PathLike, where: str) -> Any:
    """The JSON document in ``path``; fails only with ``GenomeFormatError``
    (missing, unreadable, too large, not UTF-8, not JSON, nested too deeply)."""
    try:
        if os.path.exists(path) and not os.path.isdir(path) and not os.path.isfile(path):
            raise _fail(where, "not a regular file")  # a FIFO or device would block or never end
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise _fail(where, "no such file") from None
    except IsADirectoryError:
        raise _fail(where, "is a folder, not a file") from None
    except OSError as e:
        raise _fail(where, f"cannot be read ({e.strerror or e})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise _fail(where, f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise _fail(where, "not UTF-8 text") from None
    return parse_json(text, where)


#: What makes a figure file differ between two saves of the same figure: the date
#: (SVG, PDF); SVG's element ids, drawn from a salt (fixed in :func:`save_figure`).
_UNDATED = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> None:
    """``fig.savefig`` to ``path``, atomically and the same bytes from the same
    figure (a report made again from the same records changes no file); the format
    is ``path``'s suffix unless ``format`` is given."""
    import io

    import matplotlib

    path = Path(path)
    fmt = str(kwargs.pop("format", None) or path.suffix.lstrip(".")
              or matplotlib.rcParams["savefig.format"]).lower()
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "swarmevo"}):
        fig.savefig(buf, format=fmt, metadata=_UNDATED.get(fmt), **kwargs)
    atomic_write_bytes(path, buf.getvalue())
