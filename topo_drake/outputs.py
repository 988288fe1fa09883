"""Outputs of one run as a transaction: staged beside their targets, moved into place at the end.

A run declares its outputs before any work (:meth:`OutputTransaction.add_file`,
:meth:`OutputTransaction.add_folder`), which refuses

- an output that resolves to an input or any other file the run reads (or, for a folder,
  contains one): the input would be overwritten or deleted;
- two outputs that resolve to the same path;
- an existing folder that holds files topo-drake did not write (it would be replaced);
- a folder another run is writing at the same time (an ``flock`` on ``.NAME.lock`` beside it).

Writers then write into the staged paths (a temporary file ``.NAME.PID.XXXX.tmp`` beside
each file, a temporary folder ``.NAME.PID.XXXX.tmp`` beside each folder, PID the writer's
process id). :meth:`commit` moves them
into place: a file by ``os.replace``; a folder by an atomic exchange with the old one
(``renameat2(RENAME_EXCHANGE)`` on Linux, else two renames), after which the old one is
deleted. An interrupted or failed run (:meth:`abort`, also on any exception inside the
``with`` block) removes what it staged and the folders it created, so the previous result
stays as it was and no empty folder is left behind. A run that cannot clean up (SIGKILL,
power loss) leaves its staged paths; the next run declaring the same output removes those
whose writer process no longer exists.
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

from topo_drake.errors import ParameterError

MARKER = ".topo-drake"  # written into every output folder: the folder may be replaced by a later run
RESULT_SUFFIXES = (".json", ".png", ".html", ".csv", ".md")


def _same(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    real, base = Path(os.path.realpath(path)), Path(os.path.realpath(folder))
    return real == base or base in real.parents


class OutputTransaction:
    """The output files and folders of one run (see the module doc).

    Args:
        inputs: the run's input files; reads: other files and folders it reads. No output may
            resolve to, contain or lie inside one.
    """

    def __init__(self, inputs=(), reads=()):
        self.inputs = [Path(r) for r in inputs if r is not None]
        self.reads = self.inputs + [Path(r) for r in reads if r is not None]
        self.files: list[tuple[Path, Path]] = []  # (target, staged)
        self.folders: list[tuple[Path, Path]] = []
        self.created: list[Path] = []  # parent folders this run created
        self.locks: list[tuple[Path, int]] = []
        self.done = False

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if not self.done:
            self.abort()
        return False

    # ---------------------------------------------------------------- declaring
    def _check_target(self, path: Path, what: str) -> None:
        for r in self.reads:
            if _same(path, r):
                relation = "is"
            elif _inside(r, path):
                relation = "contains"
            elif r.is_dir() and _inside(path, r):
                relation = "is inside"
            else:
                continue
            which = "the input" if r in self.inputs else "a file the run reads:"
            raise ParameterError(f"the {what} output {path} {relation} {which} {r}; choose another path")
        for target, _ in self.files + self.folders:
            if _same(path, target) or _inside(path, target) or _inside(target, path):
                raise ParameterError(
                    f"the {what} {path} is also another output ({target}); give each its own path"
                )

    def _parent(self, path: Path, what: str, create: bool) -> Path:
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            if not create:
                raise ParameterError(f"cannot write {what} {path}: folder {parent} does not exist")
            missing = [p for p in [parent, *parent.parents] if not p.exists()]
            try:
                parent.mkdir(parents=True)
            except OSError as exc:
                raise ParameterError(
                    f"cannot create the folder of {what} {path}: {exc.strerror or exc}"
                ) from exc
            self.created.extend(missing)  # deepest first
        if not os.access(parent, os.W_OK):
            raise ParameterError(f"cannot write {what} {path}: folder {parent} is not writable")
        return parent

    def add_file(self, path, what: str = "output") -> Path:
        """Declare an output file; return the staged path to write it to."""
        path = Path(path)
        if path.is_dir():
            raise ParameterError(f"{what} path {path} is a directory; give a file name")
        self._check_target(path, what)
        parent = self._parent(path, what, create=False)
        _remove_stale(parent, path.name)
        fd, tmp = tempfile.mkstemp(prefix=_prefix(path), suffix=f".tmp{path.suffix}", dir=parent)
        os.close(fd)
        self.files.append((path, Path(tmp)))
        return Path(tmp)

    def add_folder(self, path, what: str = "output folder") -> Path:
        """Declare an output folder (replaced as a whole); lock it; return the staged folder."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise ParameterError(f"the {what} {path} is a file, not a folder")
        self._check_target(path, what)
        if path.is_dir():
            foreign = [e.name for e in os.scandir(path) if e.name != MARKER and not _result_entry(e)]
            if foreign and not (path / MARKER).exists():
                raise ParameterError(
                    f"the {what} {path} holds files topo-drake did not write "
                    f"({', '.join(sorted(foreign)[:3])}); choose an empty or new folder"
                )
        parent = self._parent(path, what, create=True)
        self._lock(parent / f".{path.name}.lock", path)
        _remove_stale(parent, path.name)
        staged = Path(tempfile.mkdtemp(prefix=_prefix(path), suffix=".tmp", dir=parent))
        os.chmod(staged, 0o777 & ~_umask())
        (staged / MARKER).write_text("written by topo-drake; a later run may replace this folder\n")
        self.folders.append((path, staged))
        return staged

    def _lock(self, lock: Path, path: Path) -> None:
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise ParameterError(
                    f"another topo-drake run is writing {path} (lock {lock}); "
                    f"wait for it or choose another --out"
                ) from None
            try:  # the holder before us may have unlinked the file we locked: lock the current one
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.write(fd, f"{os.getpid()}\n".encode())
                self.locks.append((lock, fd))
                return
            os.close(fd)

    # ---------------------------------------------------------------- finishing
    def commit(self) -> None:
        """Move every staged output into place."""
        umask = _umask()
        for target, staged in self.files:
            os.chmod(staged, 0o666 & ~umask)
            os.replace(staged, target)
        for target, staged in self.folders:
            if target.exists():
                if _exchange(staged, target):
                    shutil.rmtree(staged, ignore_errors=True)  # now the old folder
                else:
                    old = Path(tempfile.mkdtemp(prefix=_prefix(target), suffix=".old", dir=target.parent))
                    os.rename(target, old / target.name)
                    os.rename(staged, target)
                    shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(staged, target)
        self.done = True
        self._unlock()

    def abort(self) -> None:
        """Remove everything staged and the folders this run created."""
        for _, staged in self.files:
            if staged.exists():
                staged.unlink()
        for _, staged in self.folders:
            shutil.rmtree(staged, ignore_errors=True)
        self._unlock()
        for folder in self.created:
            try:
                folder.rmdir()
            except OSError:
                break
        self.done = True

    def _unlock(self) -> None:
        for lock, fd in self.locks:
            try:
                lock.unlink()
            except FileNotFoundError:
                pass
            os.close(fd)
        self.locks = []


def _prefix(path: Path) -> str:
    """Prefix of the staged paths of ``path`` written by this process: ``.NAME.PID.``."""
    return f".{path.name}.{os.getpid()}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _remove_stale(parent: Path, name: str) -> None:
    """Remove the staged paths of ``parent/name`` (``.NAME.PID.XXXX.tmp*``, ``.old``) whose
    writer process ``PID`` has ended without cleaning up."""
    head = f".{name}."
    for entry in os.scandir(parent):
        if not entry.name.startswith(head):
            continue
        pid, _, rest = entry.name[len(head) :].partition(".")
        if not pid.isdigit() or not (".tmp" in rest or rest.endswith(".old")) or _alive(int(pid)):
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            try:
                os.unlink(entry.path)
            except FileNotFoundError:
                pass


def _result_entry(entry) -> bool:
    """A file a run writes (by suffix), or a folder holding only such files."""
    if entry.is_symlink():
        return False
    if entry.is_file():
        return entry.name.endswith(RESULT_SUFFIXES)
    return entry.is_dir() and all(_result_entry(e) for e in os.scandir(entry.path))


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False when unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return rc == 0
