"""Atomic output files: a reader sees the old file or the complete new one, never a torn one.

:func:`atomic_text_writer` writes into a hidden temporary file in the target's directory
(same file system, so the final rename is atomic, POSIX ``rename(2)``) and
``os.replace``-s it over the target only when the ``with`` block completes. On an exception
the temporary file is removed and an existing target is left untouched. What an
interrupted computation had finished belongs under a name nobody mistakes for a finished
file, :func:`partial_path` (``family.csv`` → ``family.partial.csv``), itself written
atomically. The file gets the permissions an ordinary ``open(path, "w")`` would
give (those of the file it replaces, or ``0o666`` minus the umask), not ``mkstemp``'s 0600.

What is replaced is what ``open(path, "w")`` would write to (:func:`destination`): a symbolic
link is followed to its final target, which is replaced atomically while the link stays a link;
a target that is not a regular file (a device such as ``/dev/null``, a FIFO, a socket) is never
replaced but written directly, since renaming over it would destroy it; a directory is refused.

Example
-------
>>> import os, tempfile
>>> d = tempfile.mkdtemp()
>>> target = os.path.join(d, "rows.csv")
>>> with atomic_text_writer(target) as f:
...     _ = f.write("a,b\\n1,2\\n")
>>> open(target).read()
'a,b\\n1,2\\n'
>>> try:
...     with atomic_text_writer(target) as f:
...         _ = f.write("a,b\\n3,")
...         raise RuntimeError("the computation failed")
... except RuntimeError:
...     pass
>>> open(target).read(), sorted(os.listdir(d))      # the old file, no debris
('a,b\\n1,2\\n', ['rows.csv'])
"""
from __future__ import annotations

import os
import secrets
import stat
from contextlib import contextmanager
from pathlib import Path

__all__ = ["AtomicTextFile", "atomic_text_writer", "destination", "partial_path", "write_atomic"]


def destination(path) -> tuple[Path, bool]:
    """Where writing ``path`` lands, and whether it must be written in place.

    Returns ``(target, direct)``: ``target`` is ``path`` with every symbolic link followed (a
    dangling link gives the file it names); ``direct`` is True when ``target`` exists and is not a
    regular file (a device, a FIFO, a socket), which must be written in place, never replaced.
    Raises ``IsADirectoryError`` for a directory.

    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> os.symlink("real.csv", os.path.join(d, "link.csv"))
    >>> target, direct = destination(os.path.join(d, "link.csv"))
    >>> target.name, direct
    ('real.csv', False)
    >>> destination(os.devnull)
    (PosixPath('/dev/null'), True)
    """
    target = Path(os.path.realpath(path))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target, False
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(21, "Is a directory", str(path))
    return target, not stat.S_ISREG(mode)


def partial_path(path) -> Path:
    """Where an unfinished output goes: ``dir/name.partial.ext`` (``dir/name.partial`` without extension)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.partial{p.suffix}")


def _create_temporary(path: Path) -> tuple[int, Path]:
    """A new hidden file next to ``path``, created 0o666 minus the umask (by the kernel, so no
    thread-unsafe ``os.umask`` round trip), then given ``path``'s mode if ``path`` exists."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            fd = os.open(tmp, flags, 0o666)
        except FileExistsError:
            continue
        try:
            os.fchmod(fd, os.stat(path).st_mode & 0o7777)
        except FileNotFoundError:
            pass
        except BaseException:
            os.close(fd)
            os.unlink(tmp)
            raise
        return fd, tmp
    raise FileExistsError(17, "no free temporary name", str(path))


class AtomicTextFile:
    """A text file being written to a temporary name next to ``path``.

    Usually through :func:`atomic_text_writer`. ``write`` and ``flush`` act on the temporary
    file (hidden: ``.NAME.<random>.tmp`` in the directory of the link-resolved target, see
    :func:`destination`); ``commit`` publishes it as that target; ``discard`` removes it. After
    either the object is closed and both do nothing. A target that is not a regular file (a
    device, a FIFO) is opened and written directly (``tmp_path`` is None): ``commit`` flushes and
    closes it, ``discard`` closes it (what was written stays written).

    Raises ``OSError`` (from the operating system) when the directory is not writable;
    ``IsADirectoryError`` when ``path`` is a directory.
    """

    def __init__(self, path, *, newline: str | None = None, encoding: str = "utf-8"):
        self.path = Path(path)
        self.target, direct = destination(self.path)
        if direct:
            self.tmp_path = None
            self._fh = open(self.target, "w", newline=newline, encoding=encoding)
            self.closed = False
            return
        fd, self.tmp_path = _create_temporary(self.target)
        try:
            self._fh = os.fdopen(fd, "w", newline=newline, encoding=encoding)
        except BaseException:
            os.close(fd)
            os.unlink(self.tmp_path)
            raise
        self.closed = False

    def write(self, text: str) -> int:
        return self._fh.write(text)

    def flush(self) -> None:
        """Flush to the operating system (whole writes survive the process being killed)."""
        self._fh.flush()

    def commit(self) -> None:
        """Flush, fsync and rename the file over ``path`` (atomic); on failure remove it."""
        if self.closed:
            return
        self.closed = True
        if self.tmp_path is None:       # a device or FIFO: written in place
            try:
                self._fh.flush()
            finally:
                self._fh.close()
            return
        try:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            os.replace(self.tmp_path, self.target)
        except BaseException:
            self._remove()
            raise

    def _remove(self) -> None:
        try:
            self._fh.close()
        except OSError:
            pass
        if self.tmp_path is None:
            return
        try:
            os.unlink(self.tmp_path)
        except FileNotFoundError:
            pass

    def discard(self) -> None:
        """Remove the temporary file; ``path`` is untouched."""
        if not self.closed:
            self.closed = True
            self._remove()


@contextmanager
def atomic_text_writer(path, *, newline: str | None = None, encoding: str = "utf-8"):
    """Open ``path`` for writing text atomically (see the module docstring).

    Yields an :class:`AtomicTextFile`. On normal exit of the ``with`` block the file is
    flushed, fsync-ed and renamed over ``path``; on an exception it is discarded and the
    exception propagates.
    """
    f = AtomicTextFile(path, newline=newline, encoding=encoding)
    try:
        yield f
    except BaseException:
        f.discard()
        raise
    f.commit()


def write_atomic(path, data: bytes | str, *, encoding: str = "utf-8", parents: bool = False) -> Path:
    """Write ``data`` (bytes, or text encoded with ``encoding``) to ``path`` atomically and
    durably: a hidden temporary file next to it, fsync, rename, fsync of the directory (see the
    module docstring); on failure the temporary file is removed and an existing ``path`` is
    untouched. A symbolic link is followed to its target; a device or FIFO is written directly
    (:func:`destination`). With ``parents`` missing parent directories are created first.
    Returns the path.

    >>> import os, tempfile
    >>> p = write_atomic(os.path.join(tempfile.mkdtemp(), "x.bin"), b"ab")
    >>> p.read_bytes()
    b'ab'
    """
    path = Path(path)
    if parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode(encoding) if isinstance(data, str) else bytes(data)
    target, direct = destination(path)
    if direct:
        with open(target, "wb") as fh:
            fh.write(raw)
        return path
    fd, tmp = _create_temporary(target)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    # the rename itself survives a crash only once the directory is on disk too
    dfd = os.open(target.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
    return path
