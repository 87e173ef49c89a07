"""Atomic outputs: one file (temp + rename), or a set of files written as one.

Every writer in iblkit goes through :func:`atomic_output`: the bytes go to a
temporary file beside the target, renamed into place only when complete, so a
crash never leaves a half-written file and never touches the previous one.

A command that writes several files wraps its writing in
:func:`atomic_output_set`. Inside it, :func:`atomic_output` keeps each finished
temporary aside instead of renaming it; when the block ends without an error
all temporaries are renamed into place together, and on an error (or on
SIGINT/SIGTERM, see :func:`termination_as_interrupt`) all of them are removed,
with the folders the set created. Either every file of the set appears, or
none does.

``defer=False`` is for work that reads back what it wrote (the demo assembles
the shoot it has just synthesised): files are renamed at once and, on an
error, removed again, and the previous versions of the files it replaced are
restored.
"""
from __future__ import annotations

import contextlib
import contextvars
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

from iblkit.errors import IblkitError

_CURRENT: contextvars.ContextVar["OutputSet | None"] = contextvars.ContextVar("iblkit_output_set", default=None)
#: Sets being written in this process (what a signal handler must clean up).
_ACTIVE: list = []


def _os_error(e: OSError, path: Path, what: str) -> IblkitError:
    """An IblkitError for an OSError met while writing *path*."""
    reason = e.strerror or str(e)
    if isinstance(e, PermissionError):
        return IblkitError(f"cannot {what}: permission denied", path=e.filename or path,
                           hint="choose an output folder you can write to")
    if isinstance(e, (FileExistsError, NotADirectoryError)):
        return IblkitError(f"cannot {what}: a file is in the way ({reason})", path=e.filename or path,
                           hint="a folder in the output path is an existing file; choose another path")
    return IblkitError(f"cannot {what}: {reason}", path=e.filename or path)


#: Signal bookkeeping of :func:`signals_held` and :func:`termination_as_interrupt`.
_held = {"depth": 0, "pending": None, "act": None}


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT/SIGTERM/SIGHUP until the block is done (a step that must not be cut in two).

    A signal that arrives meanwhile is acted on when the block ends. (Masking the signal would not
    do: the kernel hands it to any thread, and Python runs its handler in the main thread.)
    """
    _held["depth"] += 1
    try:
        yield
    finally:
        _held["depth"] -= 1
        if _held["depth"] == 0 and _held["pending"] is not None and _held["act"] is not None:
            signum, _held["pending"] = _held["pending"], None
            _held["act"](signum)


class OutputSet:
    """Files written together (see :func:`atomic_output_set`)."""

    def __init__(self, defer: bool = True):
        self.defer = defer
        self.temporaries: list[Path] = []          # every temporary made, finished or not
        self.pending: list[tuple[Path, Path]] = []  # (temporary, target), renamed at commit
        self.placed: list[tuple[Path, Path | None]] = []  # (target, backup) renamed at once (defer=False)
        self.created_folders: list[Path] = []
        self.targets: list[Path] = []

    def make_folder(self, folder: Path) -> None:
        """Create *folder* (and missing parents), remembering each one created for the clean-up."""
        folder = Path(folder)
        missing = []
        p = folder
        while not p.exists():
            missing.append(p)
            if p.parent == p:
                break
            p = p.parent
        with signals_held():
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise _os_error(e, folder, "create the output folder") from None
            self.created_folders.extend(reversed(missing))

    def place(self, tmp: Path, target: Path) -> None:
        if target in self.targets:
            raise IblkitError("two outputs of one command have the same file name", path=target,
                              hint="give each output its own name")
        self.targets.append(target)
        if self.defer:
            self.pending.append((tmp, target))
            return
        with signals_held():  # the previous file moves aside and the new one in, as one step
            backup = None
            if target.exists() and not target.is_dir():
                fd, b = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".previous", dir=target.parent)
                os.close(fd)
                backup = Path(b)
                os.replace(target, backup)
            os.replace(tmp, target)
            self.placed.append((target, backup))

    def commit(self) -> None:
        with signals_held():  # the renames go together
            for tmp, target in self.pending:
                os.replace(tmp, target)
            self.pending.clear()
            self.temporaries.clear()
        for _, backup in self.placed:
            if backup is not None:
                with contextlib.suppress(OSError):
                    backup.unlink()
        self.placed.clear()

    def rollback(self) -> None:
        for tmp in self.temporaries:
            with contextlib.suppress(OSError):
                tmp.unlink()
        for target, backup in reversed(self.placed):
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, target)
                else:
                    target.unlink()
        self.pending.clear()
        self.placed.clear()
        for folder in reversed(self.created_folders):
            with contextlib.suppress(OSError):
                # only folders this set created, and only if nothing else was put there meanwhile
                if folder.is_dir() and not any(folder.iterdir()):
                    folder.rmdir()
                elif folder.is_dir() and not self.defer:
                    shutil.rmtree(folder)


@contextlib.contextmanager
def atomic_output_set(*, defer: bool = True):
    """Write several files as one set: all appear at the end, or none (see the module docstring).

    Yields the :class:`OutputSet`; :meth:`OutputSet.make_folder` creates an
    output folder that is removed again if the set fails. Sets nest: an inner
    block joins the outermost set.
    """
    outer = _CURRENT.get()
    if outer is not None:
        yield outer
        return
    s = OutputSet(defer=defer)
    token = _CURRENT.set(s)
    _ACTIVE.append(s)
    try:
        yield s
        s.commit()
    except BaseException:
        s.rollback()
        raise
    finally:
        _ACTIVE.remove(s)
        _CURRENT.reset(token)


def rollback_all() -> None:
    """Remove what every set being written has made so far (for a signal handler about to exit)."""
    for s in reversed(list(_ACTIVE)):
        s.rollback()


def current_output_set() -> OutputSet | None:
    """The set being written, if any."""
    return _CURRENT.get()


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, *, suffix: str | None = None):
    """Yield a temporary path beside *path*; rename it into place on success.

    A crash or exception leaves no half-written file, and the original (if
    any) untouched. Inside :func:`atomic_output_set` the rename waits for the
    end of the set. A folder that cannot be created or written raises
    :class:`IblkitError` naming it.
    """
    path = Path(path)
    s = _CURRENT.get()
    if s is not None:
        s.make_folder(path.parent)
    else:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise _os_error(e, path.parent, "create the output folder") from None
    if path.is_dir():
        raise IblkitError("output is an existing folder, not a file name", path=path,
                          hint="give a file name (e.g. inside that folder)")
    with signals_held():  # a temporary is made and registered for the clean-up in one step
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix, dir=path.parent)
        except OSError as e:
            raise _os_error(e, path.parent, "write into the output folder") from None
        if s is not None:
            s.temporaries.append(Path(tmp))
    os.close(fd)
    tmp = Path(tmp)
    # mkstemp makes the file private (0600); give the output the usual umask permissions
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        if s is not None:
            s.place(tmp, path)
        else:
            os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM (or SIGHUP)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"terminated by {signal.Signals(signum).name}")


@contextlib.contextmanager
def termination_as_interrupt(on_signal=None):
    """Handle SIGTERM/SIGHUP (and, with *on_signal*, SIGINT) while the block runs.

    Python's default for SIGTERM ends the process at once, skipping every
    ``finally``: the temporaries of an output set would stay behind. Without
    *on_signal* the signal becomes a :class:`Terminated` exception, so the
    set's clean-up runs as the exception unwinds (SIGINT is a KeyboardInterrupt
    already): for code that calls iblkit in-process. With *on_signal* (the
    ``iblkit`` program) the handler removes what the sets made so far and calls
    ``on_signal(signum)``, which reports and ends the process: unwinding while
    native worker threads (SciPy's, OpenImageIO's) still read the arrays being
    freed can crash the interpreter.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def act(signum):
        if on_signal is None:
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise Terminated(signum)
        rollback_all()
        on_signal(signum)

    def handler(signum, frame):
        if _held["depth"]:
            _held["pending"] = signum
            return
        act(signum)

    sigs = [signal.SIGTERM, getattr(signal, "SIGHUP", None), signal.SIGINT]
    previous = {}
    for sig in sigs:
        if sig is None:
            continue
        try:
            previous[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):
            pass
    before = _held["act"]
    _held["act"] = act
    try:
        yield
    finally:
        _held["act"] = before
        for sig, old in previous.items():
            signal.signal(sig, old)
