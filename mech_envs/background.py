"""First use without the wait: kernels compiled by a process of their own while the numpy driver
steps.

numba compiles a task class's kernels on their first call, and a cold machine pays seconds to tens
of seconds of one core for it (BENCHMARKS.md, first use).  Where :data:`ENABLED` (the default) and
numba's disk cache does not hold them yet, the task layer (:func:`mech_envs.envs.task.compiled_step`)
starts a :class:`Compilation` instead: ``python -m mech_envs.background`` compiles them into the disk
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

The compiling processes take one lock file in turn (numba writes a function's cache index by
reading it and writing it back: two compiling the same function at once could drop an entry), and
outlive a process that ends before they do, so the next process finds the kernels cached.
"""

from __future__ import annotations

import contextlib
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
#: the lock the compiling processes take in turn
LOCK_PATH = os.path.join(tempfile.gettempdir(), f"mech_envs-compile-{os.getuid()}.lock")


class Compilation:
    """``function(*arguments)`` (``function`` named ``"module:qualified_name"``, importable in a
    fresh interpreter with this process's ``sys.path``) run by ``python -m mech_envs.background``."""

    def __init__(self, function: str, arguments: tuple, name: str):
        self.name = name
        self._log = tempfile.TemporaryFile()
        self._process = subprocess.Popen(
            [sys.executable, "-m", __name__],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
            start_new_session=True,  # a Ctrl-C in the terminal is the user's process's, not its
        )
        self._process.stdin.write(pickle.dumps((list(sys.path), function, arguments)))
        self._process.stdin.close()
        self._next_look = 0.0

    def done(self) -> bool:
        """Whether the process has ended (it is looked at once per :data:`POLL_INTERVAL`)."""
        if self._process.returncode is not None:
            return True
        now = time.monotonic()
        if now < self._next_look:
            return False
        self._next_look = now + POLL_INTERVAL
        return self._process.poll() is not None

    def wait(self) -> None:
        self._process.wait()

    def failure(self) -> str | None:
        """What the process wrote before it failed (None: it succeeded, or runs)."""
        if not self._process.returncode:
            return None
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        return "\n".join(lines[-6:]) or f"exit status {self._process.returncode}"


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
    """The compiling process: read ``(sys.path, function, arguments)`` from stdin, take the lock,
    call the function."""
    path, function, arguments = pickle.loads(sys.stdin.buffer.read())
    sys.path[:] = path
    target = resolve(function)
    with open(LOCK_PATH, "a") as lock:
        if fcntl is not None:
            fcntl.flock(lock, fcntl.LOCK_EX)
        target(*arguments)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(_run_compilation())
    except Exception:  # noqa: BLE001 (the parent reads it: Compilation.failure)
        traceback.print_exc()
        sys.exit(1)
