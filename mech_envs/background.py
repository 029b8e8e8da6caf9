"""First use without the wait: kernels compiled by a process of their own while the numpy driver
steps.

numba compiles a task class's kernels on their first call, and a cold machine pays seconds to tens
of seconds of one core for it (BENCHMARKS.md, first use).  Where :data:`ENABLED` (the default) and
numba's disk cache does not hold them yet, the task layer (:func:`mech_envs.envs.task.compiled_step`)
starts a :class:`Compilation` instead: a Python process of its own compiles them into the disk
cache on another core, while the numpy reference driver stands in (``MECH_ENVS_FAST=0``'s driver,
which agrees with the compiled one to 1e-12 per step: tests/test_task.py); the env's first step
after the compilation has ended loads them and runs them, in the middle of an episode if need be.
A warm machine never sees the stand-in.

Why a process, not a thread: numba's compiler is Python, and its thousands of short calls into LLVM
each give up the GIL and wait to take it back from a thread that steps the env; on a thread, a
compile of 14 s took more than 10 minutes beside a stepping env (measured: IntermediateAxis).

``MECH_ENVS_COMPILE=wait`` compiles in the caller instead, as numba does by itself: every step of
every episode on the compiled driver, for runs that must repeat to the last bit on machines whose
caches differ.  (On one machine a run repeats either way once its kernels are cached.)

The compiling processes of one numba cache take one lock file in turn (numba writes a function's
cache index by reading it and writing it back: two compiling the same function at once could drop
an entry; a compile in the caller does not take it), and outlive a process that ends before they
do, so the next process finds the kernels cached.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
import traceback

try:
    import fcntl
except ImportError:  # not POSIX: the processes do not take turns
    fcntl = None

_MODES = ("background", "wait")
_mode = os.environ.get("MECH_ENVS_COMPILE", "background")
if _mode not in _MODES:
    raise ValueError(f"MECH_ENVS_COMPILE must be one of {_MODES}, got {_mode!r}")

#: whether a first use compiles its kernels in a process of their own (``MECH_ENVS_COMPILE``)
ENABLED: bool = _mode == "background"
#: seconds between two looks at whether a compilation has ended (a step asks at every call)
POLL_INTERVAL = 0.05


#: the compiling process's first line: this process's ``sys.path`` before anything is imported, so
#: that it imports the very mech_envs (and the user's modules) this process does
_BOOTSTRAP = (
    "import pickle, sys; sys.path[:] = pickle.load(sys.stdin.buffer); "
    "from mech_envs.background import _run_compilation; sys.exit(_run_compilation())"
)


class Compilation:
    """``function(*arguments)`` (``function`` named ``"module:qualified_name"``, importable in a
    fresh interpreter with this process's ``sys.path``) run by a process of its own.  It writes
    its outcome to a status file, which any process can read: a process forked from this one
    cannot wait for a process that is not its child (its ``poll()`` would say it has ended)."""

    def __init__(self, function: str, arguments: tuple, name: str):
        self.name = name
        self._log = tempfile.TemporaryFile()
        handle, self._status_path = tempfile.mkstemp(prefix="mech_envs-compile-", suffix=".status")
        os.close(handle)
        self._owner, self._status, self._next_look = os.getpid(), "", 0.0
        self._process = subprocess.Popen(
            [sys.executable, "-c", _BOOTSTRAP],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
            start_new_session=True,  # a Ctrl-C in the terminal is the user's process's, not its
        )
        payload = (function, arguments, self._status_path)
        self._process.stdin.write(pickle.dumps(list(sys.path)) + pickle.dumps(payload))
        self._process.stdin.close()

    def done(self) -> bool:
        """Whether the process has ended (looked at once per :data:`POLL_INTERVAL`)."""
        if self._status:
            return True
        now = time.monotonic()
        if now < self._next_look:
            return False
        self._next_look = now + POLL_INTERVAL
        try:
            with open(self._status_path) as status:
                self._status = status.read().strip()
        except FileNotFoundError:  # read and removed by the process that started it
            self._status = "0"
        if os.getpid() == self._owner and self._process.poll() is not None:
            # ended (and reaped); killed before it wrote a status: a failure
            self._status = self._status or "1"
        if self._status and os.getpid() == self._owner:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._status_path)
        return bool(self._status)

    def wait(self) -> None:
        """Until the process has ended (in the process that started it)."""
        self._process.wait()
        self._next_look = 0.0
        self.done()

    def failure(self) -> str | None:
        """What the process wrote before it failed (None: it succeeded, or runs)."""
        if self._status != "1":
            return None
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        return "\n".join(lines[-6:]) or f"exit status {self._process.returncode}"

    def __repr__(self):  # what a user printing a stand-in's compilation sees
        state = "failed" if self.failure() is not None else "done" if self.done() else "running"
        return f"<Compilation of {self.name}: {state}>"

    def __copy__(self):  # a copied env (copy.deepcopy of a vector env) waits for the same process
        return self

    def __deepcopy__(self, memo):
        return self


def resolve(reference: str):
    """What a ``"module:qualified_name"`` reference names (imported)."""
    module, _, qualified = reference.partition(":")
    target = importlib.import_module(module)
    for name in qualified.split("."):
        target = getattr(target, name)
    return target


@contextlib.contextmanager
def waiting():
    """Compile first uses in the caller inside the block (:mod:`mech_envs.warm`: a process that is
    there to fill the cache)."""
    global ENABLED
    before, ENABLED = ENABLED, False
    try:
        yield
    finally:
        ENABLED = before


def _run_compilation() -> int:
    """The compiling process (after :data:`_BOOTSTRAP` has set ``sys.path``): read ``(function,
    arguments, status path)`` from stdin, take the lock, call the function, write the status."""
    function, arguments, status_path = pickle.load(sys.stdin.buffer)
    outcome = "1"
    try:
        target = resolve(function)
        with open(_lock_path(), "a") as lock:
            if fcntl is not None:
                fcntl.flock(lock, fcntl.LOCK_EX)
            target(*arguments)
        outcome = "0"
    except Exception:  # noqa: BLE001 (the parent reads it: Compilation.failure)
        traceback.print_exc()
    finally:
        with open(status_path, "w") as status:
            status.write(outcome)
    return int(outcome)


def _lock_path() -> str:
    """The lock file of the processes that compile into this numba cache (``NUMBA_CACHE_DIR``, or
    the default: next to the sources)."""
    cache = os.environ.get("NUMBA_CACHE_DIR", "")
    key = hashlib.sha256(cache.encode()).hexdigest()[:12]
    return os.path.join(
        tempfile.gettempdir(), f"mech_envs-compile-{getattr(os, 'getuid', int)()}-{key}.lock"
    )
