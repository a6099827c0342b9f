"""Machine and versions line printed by every benchmark."""

import importlib.metadata
import os
import platform


def describe() -> str:
    versions = {}
    for pkg in ("pin", "mujoco", "pybullet", "numpy", "scipy", "sympy"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "absent"
    cpu = platform.processor() or platform.machine()
    return (f"machine: {platform.system()} {platform.machine()} ({cpu}), {os.cpu_count()} cores; "
            f"Python {platform.python_version()}; "
            + ", ".join(f"{k} {v}" for k, v in versions.items()))
