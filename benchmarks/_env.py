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


def cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) clock ticks of all CPUs so far (Linux /proc/stat), else None. On a virtual
    machine, steal is the time the hypervisor gave the machine's CPUs to someone else."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return None
    return fields[7], sum(fields)


def steal_share(before: tuple[int, int] | None, after: tuple[int, int] | None) -> str:
    """The hypervisor's share of the CPU time between two :func:`cpu_ticks` readings."""
    if before is None or after is None or after[1] <= before[1]:
        return "steal n/a"
    return f"steal {100 * (after[0] - before[0]) / (after[1] - before[1]):.0f} %"
