"""A test package installed the way a user installs a plugin, without touching this environment."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def pip_target(package_dir: Path, site: Path, distribution: str) -> Path:
    """``package_dir`` installed by pip into ``site`` (``--target``, no dependencies), checked
    to have written ``distribution``'s metadata; returns ``site`` (put it on PYTHONPATH)."""
    out = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                          "--target", str(site), str(package_dir)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert list(site.glob(f"{distribution}-*.dist-info")), "pip wrote no distribution metadata"
    return site
