"""The node binary (or any other child: the mock PR2) as a subprocess: started
with its arguments, stdout and stderr collected, stopped with SIGINT (the
node publishes a zero twist and leaves the graph), then SIGTERM, then
SIGKILL.  No rclpy here.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence

REPO = Path(__file__).resolve().parents[2]
BIN_ENV = "COMPLIANT_PIVOT_BIN"
DEBUG_BIN = REPO / "target" / "debug" / "compliant_pivot"
RELEASE_BIN = REPO / "target" / "release" / "compliant_pivot"


def node_binary(release: bool = False) -> Path:
    """The node binary to run: $COMPLIANT_PIVOT_BIN if set, else the cargo
    build of this tree: debug (``cargo build --bin compliant_pivot`` first,
    a no-op when up to date) or release (built only when missing: about 2
    min from scratch on 2 cores).  FileNotFoundError when the binary given
    does not exist or cargo is missing; CalledProcessError when the build
    fails."""
    given = os.environ.get(BIN_ENV)
    if given:
        path = Path(given)
        if not path.is_file():
            raise FileNotFoundError(f"{BIN_ENV}={given}: no such file")
        return path
    path = RELEASE_BIN if release else DEBUG_BIN
    if release and path.is_file():
        return path
    if shutil.which("cargo") is None:
        raise FileNotFoundError(f"cargo not found to build {path.relative_to(REPO)} (or set {BIN_ENV})")
    cmd = ["cargo", "build", "--quiet", "--bin", "compliant_pivot"] + (["--release"] if release else [])
    subprocess.run(cmd, cwd=REPO, check=True)
    return path


def _prctl():
    try:
        return ctypes.CDLL("libc.so.6", use_errno=True).prctl
    except OSError:  # not glibc Linux
        return None


# Looked up here, in the parent: the child between fork and exec only calls it.
_PRCTL = _prctl()
_PR_SET_PDEATHSIG = 1


def _child_setup():
    """In the child: default SIGINT/SIGTERM (a parent started in the
    background by a shell ignores SIGINT, and that would be inherited), and
    SIGTERM when the parent dies (Linux)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """A child process, stdout and stderr together either collected in memory
    (``output()``) or written to ``log`` (a file, opened here, headed by the
    command line).

    ``own_group``: in a process group of its own, and ``stop`` signals the
    whole group; ``die_with_parent``: it gets SIGTERM when this process dies.
    """

    def __init__(self, argv: Sequence, *, env: Optional[Mapping[str, str]] = None, log: Optional[Path] = None,
                 cwd: Path = REPO, own_group: bool = False, die_with_parent: bool = False):
        self.argv = [str(a) for a in argv]
        self.log_path = log
        self.lines: List[str] = []
        self._log = None
        self._reader = None
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
            self._log = open(log, "w")
            self._log.write("$ " + " ".join(self.argv) + "\n")
            self._log.flush()
        self.proc = subprocess.Popen(
            self.argv, stdin=subprocess.DEVNULL, stdout=self._log or subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=None if env is None else dict(env), cwd=str(cwd), start_new_session=own_group,
            preexec_fn=_child_setup if die_with_parent else None)
        self.own_group = own_group
        if self._log is None:
            self._reader = threading.Thread(target=self._read, daemon=True)
            self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def returncode(self) -> Optional[int]:
        return self.proc.returncode

    def poll(self) -> Optional[int]:
        return self.proc.poll()

    def wait(self, timeout: Optional[float] = None) -> int:
        """Wait for it to exit (subprocess.TimeoutExpired past ``timeout``);
        then its output is complete.  Returns the exit status."""
        rc = self.proc.wait(timeout=timeout)
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        return rc

    def output(self) -> str:
        """Everything it printed so far (stdout and stderr)."""
        if self.log_path is not None:
            try:
                return self.log_path.read_text(errors="replace")
            except OSError:
                return ""
        return "\n".join(self.lines)

    def wait_output(self, text: str, timeout: float) -> bool:
        """Wait until ``text`` appears in its output; False at the deadline."""
        deadline = time.monotonic() + timeout
        while text not in self.output():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def send_signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def _signal(self, sig: int) -> bool:
        try:
            if self.own_group:
                os.killpg(self.proc.pid, sig)
            else:
                self.proc.send_signal(sig)
        except ProcessLookupError:
            return False
        return True

    def stop(self, timeout: float = 5.0) -> Optional[int]:
        """SIGINT and ``timeout`` s to exit, then SIGTERM (2 s), then SIGKILL;
        returns the exit status."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.proc.poll() is not None or not self._signal(sig):
                break
            try:
                self.proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        try:
            self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            pass
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        if self._log is not None:
            self._log.close()
        return self.proc.returncode


def node_argv(binary, ros_args: Sequence[str] = (), params: Sequence[str] = (),
              own_args: Sequence[str] = ()) -> List[str]:
    """``binary [own_args] --ros-args [ros_args] -p param ...``"""
    argv = [str(binary), *own_args, "--ros-args", *ros_args]
    for p in params:
        argv += ["-p", p]
    return argv


def start_node(binary, ros_args: Sequence[str] = (), params: Sequence[str] = (), own_args: Sequence[str] = (),
               *, env: Optional[Mapping[str, str]] = None, rust_log: str = "info", **child_kw) -> Child:
    """Start the node binary (``node_argv``) with RUST_LOG=``rust_log``
    unless the environment sets it; ``child_kw`` go to ``Child``."""
    env: Dict[str, str] = dict(os.environ if env is None else env)
    env.setdefault("RUST_LOG", rust_log)
    return Child(node_argv(binary, ros_args, params, own_args), env=env, **child_kw)
