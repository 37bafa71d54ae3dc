"""Child processes of a mission: started with their output in log files, ended by their own handle."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from protocol.errors import XdroneError
from protocol.stop_flag import StopFlag, restore_handlers

XDRONE = [sys.executable, "-m", "xdrone.cli"]
PARENT_ENV = "XDRONE_PARENT_PID"
"""Set in every child's environment: the child asks the kernel to end it when this parent dies."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Signals that stop a launcher cleanly: Ctrl-C, a service manager's stop, a closed terminal."""


class Stopped(XdroneError):
    """The launcher was told to stop by a signal; its children have been ended."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}; every child process was ended")
        self.exit_code = 128 + signum


_active: StopFlag | None = None
"""The stop flag of the running `stop_signals` block (signals are per process, so one at a time)."""


@contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block Ctrl-C, SIGTERM and SIGHUP only set a flag; the launcher's waits raise at safe points. A
    block that a stop signal ended leaves them so (the process is ending by that signal).

    Why not raise from the handler: an exception raised there lands anywhere in the main thread, and one
    that lands inside `Popen.wait` between its lock's acquire and its `try` leaks the lock, after which
    `poll()` answers None for good and every later wait for a child runs to its timeout (bpo-29988).
    """
    global _active
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    flag = StopFlag()
    old = flag.on_signals(*STOP_SIGNALS)
    _active = flag
    try:
        yield
    finally:
        if not flag.requested:
            restore_handlers(old)
        # else the run ends by that signal, and further ones keep only setting the flag: restored, Ctrl-C's handler
        # would raise again anywhere in the unwinding, in a weakref callback too ("Exception ignored ... Traceback"
        # for a user hammering Ctrl-C); the command line's exit path (`xdrone.cli.entry`) takes them over
        _active = None
    _raise_if_requested(flag)  # a signal after the last safe point still ends the run as a stopped one


def _raise_if_requested(flag: StopFlag) -> None:
    if not flag.requested:
        return
    if flag.signum in (None, signal.SIGINT):
        raise KeyboardInterrupt
    raise Stopped(flag.signum)


def check_stopped() -> None:
    """Raise KeyboardInterrupt (Ctrl-C) or Stopped (SIGTERM, SIGHUP) if a stop signal came; a safe point."""
    if _active is not None:
        _raise_if_requested(_active)


def free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """`n` distinct UDP ports that are free on `host` right now (chosen by the OS)."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((host, 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


def free_udp_port(host: str = "127.0.0.1") -> int:
    """One UDP port that is free on `host` right now."""
    return free_udp_ports(1, host)[0]


def end_process(proc: subprocess.Popen, timeout: float = 10.0,
                signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)) -> int:
    """End `proc` by its own handle: each signal in turn, waiting `timeout` s after each."""
    for sig in signals:
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            continue
    if proc.poll() is None:  # every signal ignored: SIGKILL cannot be, so this is the last word
        proc.kill()
        proc.wait(timeout)
    return proc.returncode


class Child:
    """One `xdrone` subcommand running as a child process, its output copied to a log file."""

    def __init__(self, name: str, args: list[str], log_path: Path, passthrough: bool = False,
                 ready_marker: str | None = None) -> None:
        self.name = name
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log: IO[str] = log_path.open("w")
        self.ready = threading.Event()
        self._marker = ready_marker
        env = dict(os.environ, PYTHONUNBUFFERED="1", **{PARENT_ENV: str(os.getpid())})
        # The child inherits this thread's signal mask: it starts with SIGINT blocked, so a stop that comes
        # while it is still importing waits for `xdrone.cli.main` to unblock it (a library's bare `except:`
        # swallowed such a Ctrl-C, and the child ran on until SIGTERM).
        self._terminal = _terminal_settings() if passthrough else None
        masked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            # A passthrough child (the console view) shares the terminal: its keyboard too, for typed questions.
            self.proc = subprocess.Popen([*XDRONE, *args], stdin=None if passthrough else subprocess.DEVNULL,
                                         stdout=None if passthrough else subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, env=env)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, masked)
        self.last_error = ""
        self._threads = []
        if self.proc.stdout is not None:
            self._threads.append(self._pump(self.proc.stdout, check_ready=True))
        self._threads.append(self._pump(self.proc.stderr, check_ready=False, is_err=True))
        if ready_marker is None:
            self.ready.set()

    def _pump(self, stream, check_ready: bool, is_err: bool = False) -> threading.Thread:
        def run() -> None:
            for line in stream:
                self._log.write(line)
                self._log.flush()
                if is_err and line.strip():
                    self.last_error = line.strip()
                if check_ready and self._marker and self._marker in line:
                    self.ready.set()
        t = threading.Thread(target=run, name=f"{self.name}-output", daemon=True)
        t.start()
        return t

    def wait_ready(self, timeout: float) -> None:
        """Wait for the ready line; fail with the child's own last error when it died."""
        deadline = time.monotonic() + timeout
        while not self.ready.wait(0.05):
            check_stopped()
            if self.proc.poll() is not None:
                raise XdroneError(f"{self.name} exited with code {self.proc.returncode}: {self.last_error or 'no message'}")
            if time.monotonic() > deadline:
                raise XdroneError(f"{self.name} was not ready within {timeout:g} s (see {self.log_path})")

    def wait(self, timeout: float) -> int | None:
        """Wait for the process to end by itself; None on timeout."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> int:
        """End the process: SIGINT, then SIGTERM, then SIGKILL, each with a timeout."""
        end_process(self.proc, timeout)
        _restore_terminal(self._terminal)  # a child killed with the keyboard's echo off must not leave it off
        for t in self._threads:
            t.join(timeout=2.0)
        self._log.close()
        return self.proc.returncode


def _terminal_settings():
    """The settings of the terminal on our standard input (None when it is not one)."""
    try:
        import termios

        return termios.tcgetattr(sys.stdin.fileno()) if sys.stdin is not None and sys.stdin.isatty() else None
    except (ImportError, OSError, ValueError):
        return None


def _restore_terminal(settings) -> None:
    if settings is None:
        return
    try:
        import termios

        fd = sys.stdin.fileno()
        if termios.tcgetattr(fd) != settings:  # only then: setting it from a background job would stop us
            termios.tcsetattr(fd, termios.TCSADRAIN, settings)
    except (ImportError, OSError, ValueError):
        pass


def stop_all(children: Sequence[Child], timeout: float = 10.0) -> None:
    """End every child at once (SIGINT, then SIGTERM, then SIGKILL), immune to further stop signals meanwhile."""
    main = threading.current_thread() is threading.main_thread()
    # Why: outside `stop_signals`, a second Ctrl-C or SIGTERM during the cleanup would abandon the children still running.
    old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in STOP_SIGNALS} if main else {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [c for c in children if c.proc.poll() is None]
            for c in alive:
                c.proc.send_signal(sig)
            deadline = time.monotonic() + timeout
            for c in alive:
                try:
                    c.proc.wait(max(deadline - time.monotonic(), 0.01))
                except subprocess.TimeoutExpired:
                    pass
        for c in children:
            c.stop(timeout)  # every one has ended by now: this joins its output threads and closes its log
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
