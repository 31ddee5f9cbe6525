"""Child processes that die with the process that started them.

  subprocess.Popen(argv, preexec_fn=child_process.die_with_parent(), ...)

The child asks the kernel, between fork and exec, for SIGKILL when its parent ends
(prctl(PR_SET_PDEATHSIG)), however the parent ends: a normal exit, an exception, SIGKILL, a
test harness's timeout. A killed launcher so leaves no node behind in its ROS domain, where the
next graph or test session would hear it. The setting survives execve (the node's executable,
`ros2_run`'s exec, and the venv's bootstrapper that re-execs Python once to set
LD_LIBRARY_PATH), but not fork: a grandchild is only covered if its own parent sets it.

The kernel's "parent" here is the *thread* that forked the child, not the process: a child
started from a thread is killed when that thread ends, even if the process lives on. Start
children from the main thread, or from a thread that outlives them.

Linux only; elsewhere `die_with_parent()` gives None (Popen's default) and warns once.
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
import sys
import warnings
from collections.abc import Callable

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PR_GET_PDEATHSIG = 2

SUPPORTED = sys.platform.startswith("linux")

_prctl = None
_warned = False


def _load_prctl():
    """libc's prctl, resolved in the parent: the child between fork and exec only calls it."""
    global _prctl
    if _prctl is None:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
        prctl.restype = ctypes.c_int
        prctl.argtypes = [ctypes.c_int] + [ctypes.c_ulong] * 4
        _prctl = prctl
    return _prctl


def preexec(parent_pid: int, sig: int = signal.SIGKILL) -> None:
    """Popen's preexec_fn (in the child, after fork, before exec): have the kernel send `sig`
    when the parent ends; exit at once if `parent_pid` (the parent's pid, taken before the fork)
    has already ended, since then no signal will come. A no-op off Linux."""
    if not SUPPORTED:
        return
    if _load_prctl()(PR_SET_PDEATHSIG, sig, 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")
    # The parent may have died between fork and prctl: the child was then reparented already
    # (to init or a subreaper) and the death signal will never be sent.
    if os.getppid() != parent_pid:
        os._exit(1)


def die_with_parent(sig: int = signal.SIGKILL) -> Callable[[], None] | None:
    """A preexec_fn for subprocess.Popen that makes the child die (by `sig`) with this process,
    or rather with the calling thread (see the module docstring). None off Linux, where it
    warns once."""
    global _warned
    if not SUPPORTED:
        if not _warned:
            _warned = True
            warnings.warn(f"child processes cannot be tied to their parent on {sys.platform}: "
                          "a killed launcher leaves its nodes running", RuntimeWarning,
                          stacklevel=2)
        return None
    _load_prctl()
    return functools.partial(preexec, os.getpid(), sig)


def parent_death_signal() -> int:
    """This process's parent-death signal (0: none); for tests and diagnostics."""
    if not SUPPORTED:
        return 0
    value = ctypes.c_int(0)
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # arg2 is an int* here
    if prctl(PR_GET_PDEATHSIG, ctypes.byref(value), 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_GET_PDEATHSIG): {os.strerror(err)}")
    return value.value
