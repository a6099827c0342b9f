"""Machine and versions line printed by every benchmark."""

import importlib.metadata
import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU model name (Linux /proc/cpuinfo), else what platform reports."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    versions = {}
    for pkg in ("pin", "mujoco", "pybullet", "drake", "numpy", "scipy", "sympy"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "absent"
    return (f"machine: {platform.system()} {platform.machine()} ({cpu_model()}), "
            f"{os.cpu_count()} cores; Python {platform.python_version()}; "
            + ", ".join(f"{k} {v}" for k, v in versions.items()))
