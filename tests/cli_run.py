"""Run the CLI in-process with standard output and error captured at the file-descriptor
level (so C++ libraries' messages are seen too), and snapshot folders to prove that no file
changed or appeared."""

import contextlib
import hashlib
import io
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path


def run_main(*args, cwd=None):
    """topo_drake.cli.main(args) in this process; return (exit status, stdout, stderr)."""
    from topo_drake.cli import main

    saved_handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    out_py, err_py = io.StringIO(), io.StringIO()
    old_cwd = os.getcwd()
    with tempfile.TemporaryFile() as out_fd, tempfile.TemporaryFile() as err_fd:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(out_fd.fileno(), 1)
        os.dup2(err_fd.fileno(), 2)
        try:
            if cwd is not None:
                os.chdir(cwd)
            with contextlib.redirect_stdout(out_py), contextlib.redirect_stderr(err_py):
                try:
                    code = main([str(a) for a in args])
                except SystemExit as exc:
                    code = exc.code if isinstance(exc.code, int) else 2
        finally:
            os.chdir(old_cwd)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            for s, h in saved_handlers.items():
                signal.signal(s, h)
        out_fd.seek(0)
        err_fd.seek(0)
        out = out_py.getvalue() + out_fd.read().decode(errors="replace")
        err = err_py.getvalue() + err_fd.read().decode(errors="replace")
    return code, out, err


def run_cli(*args, cwd=None, timeout=600):
    """The real console entry point in a subprocess; (exit status, stdout, stderr)."""
    proc = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    return proc.returncode, proc.stdout, proc.stderr


def snapshot(folder) -> dict:
    """{relative path: sha256} of every file (hidden ones too) and folder under ``folder``."""
    folder = Path(folder)
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[str(Path(root, d).relative_to(folder)) + "/"] = "dir"
        for f in files:
            p = Path(root, f)
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def one_error_line(err: str, *fragments: str) -> str:
    """Assert stderr is exactly one ``topo-drake: error:`` line holding every fragment."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("topo-drake: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]
