"""Open an HTML file in headless Chromium and return the DOM its JavaScript built (the
Meshcat viewer builds its scene tree only when it runs, so the file alone does not show it)."""

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest


def dump_dom(html: Path, timeout: float) -> str:
    """The DOM of ``html`` after 5 s of virtual time; skips the test where Debian's chromium is
    missing, fails it where chromium exits with an error."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed (scripts/setup.sh installs it)")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--virtual-time-budget=5000",
                "--dump-dom",
                Path(html).resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=timeout,
            env={**os.environ, "HOME": profile},
        )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout
