"""Run directories that never contradict themselves.

A run owns its directory while it runs: a lock file (``.powderdamp.lock``, created exclusively,
holding the process id, host and start time) makes a second run into it fail, naming the
first. A directory that already holds files is refused unless the run is asked to replace it
and it holds an earlier run (:data:`RUN_MARKERS`) and nothing else (:data:`RUN_OUTPUTS`); then
the old contents go as a whole before anything new is written, so a directory never mixes two
runs, and no file by a name that runs do not write is ever removed. Every file is written to a temporary name and renamed into place
(:func:`atomic_write`): a reader, or an interrupted run, never sees half a file.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import time
from pathlib import Path

from ._core import ParameterError

LOCK = ".powderdamp.lock"

#: The files a run or a sweep writes first (``scenario.toml``, ``sweep.toml``): a directory holding
#: one of them is a powderdamp run, which ``--replace`` may remove; any other directory with files
#: in it is the user's, and is never emptied.
RUN_MARKERS = ("scenario.toml", "sweep.toml")

#: Seconds after which a lock that holds no readable holder is taken for stale (:meth:`RunDirectory._holder`).
UNREADABLE_LOCK_SECONDS = 10.0

#: The temporary names of :func:`temporary_path`, and those a run's other writers use until
#: their rename (``.checkpoint.h5.tmp``, ``.collision_<i>.partial.h5.tmp``,
#: ``.timeseries.h5.new-<pid>``), left behind by a kill.
TEMPORARY = re.compile(r"\..+\.(tmp(-\d+)?|new-\d+)")

#: The names a run or a sweep writes in its directory (the studies' files, docs/rundirs.md; a
#: collision's per-speed directories `V<speed>`; a sweep's `points`; `timeseries.partial.csv`
#: of runs made before the time series went to HDF5): ``--replace`` removes a directory's
#: contents only when every entry has one of these names, so a file of the user's by another
#: name beside a run's (or in a project folder that happens to hold a ``scenario.toml``) is
#: never removed. (A PNG, or an entry of ``frames/``, ``points/``, ``V<speed>/``, is taken for
#: the run's.)
RUN_OUTPUTS = re.compile(
    r"scenario\.toml|\.scenario\.toml\.started|sweep\.toml|diagnostics\.json|result\.json|report\.json|error\.json|results\.(csv|json)"
    r"|timeseries\.(h5|csv)|checkpoint(\.prev)?\.h5|final\.vtp|trajectory\.(pvd|lammpstrj)|frames|points"
    r"|history(_V[0-9.e+-]+)?\.csv|collision_\d+\.partial\.h5|timeseries\.partial\.csv|V[0-9.e+-]+|[^/]+\.png"
)


def foreign_entries(path: Path) -> list[str]:
    """The entries of directory ``path`` that no run writes (:data:`RUN_OUTPUTS`, the lock, the
    temporary names), sorted."""
    return sorted(p.name for p in path.iterdir()
                  if not (p.name == LOCK or TEMPORARY.fullmatch(p.name) or RUN_OUTPUTS.fullmatch(p.name)))


def temporary_path(path: Path) -> Path:
    """The temporary name in ``path``'s directory that a file is written under before its rename
    (:data:`TEMPORARY` matches it)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def atomic_write(path: Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary name in the same directory and a rename."""
    path = Path(path)
    tmp = temporary_path(path)
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunDirectory:
    """The directory of one run (a context manager holding its lock). ``replace``: remove what
    an earlier run left there first; otherwise a directory with files in it is refused."""

    def __init__(self, path: str | Path, replace: bool = False, flag: str | None = None, resume: bool = False,
                 marker: str = "scenario.toml"):
        flag = flag or ("RUN_DIR" if resume else "--out")  # how the command names the directory
        if not str(path).strip():
            raise ParameterError(f"`{flag}` is empty: give the run's directory")
        self.path = Path(path)
        self.marker = marker  # the file a run to resume must have left (a sweep: sweep.toml)
        self.replace = replace
        self.resume = resume
        self.flag = flag
        self.created = False

    def _refuse(self, why: str):
        raise ParameterError(f"`{self.flag}` {self.path}: {why}")

    def _holder(self) -> dict | None:
        lock = self.path / LOCK
        try:
            info = json.loads(lock.read_text())
        except (OSError, ValueError):
            # Unreadable: being written this moment, or left so by a kill between its creation
            # and its writing (every later take of the directory then failed): stale once older
            # than the moment its writing takes.
            try:
                if time.time() - lock.stat().st_mtime > UNREADABLE_LOCK_SECONDS:
                    lock.unlink(missing_ok=True)
            except OSError:
                pass
            return None
        if not isinstance(info, dict):
            lock.unlink(missing_ok=True)
            return None
        if info.get("host") == socket.gethostname() and not _alive(int(info.get("pid", 0))):
            lock.unlink(missing_ok=True)  # a run that died without cleaning up
            return None
        return info

    def check(self) -> None:
        """Refuse now what taking the directory would refuse (in use, a file, no run to resume,
        files without ``replace`` or that are no run), without taking it: a command checks this
        before it prints anything else."""
        if self.path.exists() and not self.path.is_dir():
            self._refuse("is a file, not a directory")
        # A run killed before its scenario.toml was in place leaves its lock (stale) or the
        # temporary names of its first files: a run's directory all the same.
        ours = self.path.exists() and ((self.path / LOCK).exists() or any(
            (self.path / m).exists() for m in RUN_MARKERS) or all(TEMPORARY.fullmatch(p.name) for p in self.path.iterdir()))
        holder = self._holder() if self.path.exists() else None
        if holder is not None:
            self._refuse(
                f"in use by another run (process {holder.get('pid')} on {holder.get('host')}, started {holder.get('started')}): "
                f"wait for it or choose another directory"
            )
        if self.resume and not (self.path / self.marker).exists():
            self._refuse(f"holds no run to resume (no {self.marker})")
        if self.path.exists() and any(self.path.iterdir()) and not self.resume:
            names = ", ".join(sorted(p.name for p in self.path.iterdir())[:4])
            if not ours:
                self._refuse(
                    f"holds files that are not a powderdamp run ({names}, …; no {' or '.join(RUN_MARKERS)}): "
                    f"choose another directory (--replace removes only an earlier run)"
                )
            if not self.replace:
                self._refuse(f"already holds a run ({names}, …): add --replace to replace it whole, or choose another directory")
            foreign = foreign_entries(self.path)
            if foreign:
                shown = ", ".join(foreign[:4]) + (", …" if len(foreign) > 4 else "")
                self._refuse(
                    f"holds files that no run writes ({shown}) beside a run's: --replace removes only a run's own files, "
                    f"so move them out or choose another directory"
                )

    def __enter__(self) -> "RunDirectory":
        self.check()
        if self.path.exists() and any(self.path.iterdir()) and not self.resume:
            for p in self.path.iterdir():
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        try:
            self.created = not self.path.exists()
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path / LOCK, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            self._refuse("another run took it a moment ago: choose another directory")
        except OSError as e:
            self._refuse(f"cannot write a run directory there ({e.strerror or e})")
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        with os.fdopen(fd, "w") as f:
            json.dump(info, f)
        return self

    def __exit__(self, *exc) -> None:
        (self.path / LOCK).unlink(missing_ok=True)

    def discard(self) -> None:
        """Remove what this run wrote (a bad input found only after it started)."""
        for p in self.path.iterdir():
            if p.name != LOCK:
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        (self.path / LOCK).unlink(missing_ok=True)
        if self.created and not any(self.path.iterdir()):
            self.path.rmdir()
