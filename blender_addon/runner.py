"""Running the wingfit binary: finding it, running a command to the end, or as a job that Blender
polls while it reads the binary's `--progress json` lines. The add-on computes nothing itself."""

import json
import os
import pathlib
import shutil
import subprocess
import threading


class WingfitError(Exception):
    """A failure to show the user as it is: the binary's own message when it has one."""


def find_binary(configured=""):
    """The configured path (an error when it cannot run: the user chose it), else `wingfit` on
    PATH, else $WINGFIT_BIN, else the target/release of the checkout this add-on was loaded from."""
    if configured:
        c = pathlib.Path(bpy_abspath(configured))
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
        raise WingfitError(f"the wingfit binary set in the add-on's preferences, {configured}, does not exist or cannot run")
    candidates = []
    on_path = shutil.which("wingfit")
    if on_path:
        candidates.append(pathlib.Path(on_path))
    if os.environ.get("WINGFIT_BIN"):
        candidates.append(pathlib.Path(os.environ["WINGFIT_BIN"]))
    here = pathlib.Path(__file__).resolve().parent
    candidates.append(here.parent / "target" / "release" / "wingfit")
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    raise WingfitError("the wingfit binary was not found: put it on PATH, or set its path in the add-on's preferences (Edit > Preferences > Add-ons > wingfit)")


def bpy_abspath(p):
    try:
        import bpy

        return bpy.path.abspath(p)
    except ImportError:
        return p


def _message(stderr):
    """The binary's error, without progress lines."""
    lines = [l for l in stderr.splitlines() if l.strip() and not l.startswith("{")]
    errors = [l.removeprefix("error: ") for l in lines if l.startswith("error")]
    return "wingfit: " + ("\n".join(errors or lines[-5:]) or "failed without a message")


def run(binary, *args):
    """Runs `wingfit ARGS` to the end and returns its standard output."""
    try:
        p = subprocess.run([binary, *map(str, args)], capture_output=True, text=True)
    except OSError as e:
        raise WingfitError(f"could not run {binary}: {e}") from e
    if p.returncode != 0:
        raise WingfitError(_message(p.stderr))
    return p.stdout


class Job:
    """`wingfit --progress json ARGS` in the background. `poll()` says whether it has ended;
    `progress` is the last (task, done, total) it reported."""

    def __init__(self, binary, *args):
        try:
            self.proc = subprocess.Popen(
                [binary, "--progress", "json", *map(str, args)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        except OSError as e:
            raise WingfitError(f"could not run {binary}: {e}") from e
        self.progress = ("starting", 0, 0)
        self._stderr = []
        self._stdout = []
        self._threads = [
            threading.Thread(target=self._read_stderr, daemon=True),
            threading.Thread(target=lambda: self._stdout.extend(self.proc.stdout), daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _read_stderr(self):
        for line in self.proc.stderr:
            self._stderr.append(line)
            if line.startswith("{"):
                try:
                    p = json.loads(line)
                    self.progress = (p.get("task", ""), p.get("done", 0), p.get("total", 0))
                except ValueError:
                    pass

    def poll(self):
        """None while running; else the exit code, once its output has been read."""
        code = self.proc.poll()
        if code is not None:
            for t in self._threads:
                t.join()
        return code

    def wait(self):
        self.proc.wait()
        return self.poll()

    def fraction(self):
        _, done, total = self.progress
        return done / total if total else 0.0

    def status(self):
        task, done, total = self.progress
        return f"wingfit: {task} {done}/{total}" if total else f"wingfit: {task}"

    def result(self):
        """Standard output of a finished job, or the binary's message as a WingfitError."""
        if self.poll() != 0:
            raise WingfitError(_message("".join(self._stderr)))
        return "".join(self._stdout)

    def cancel(self):
        if self.proc.poll() is None:
            self.proc.terminate()
