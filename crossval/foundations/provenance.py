"""Where the running crossval comes from: the git commit of the checkout it runs from.

:func:`git_commit` is what results.json records beside the versions (``versions
["crossval_commit"]``) and what the report's provenance shows.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

#: The folder holding the crossval package: a git checkout's top when crossval runs from one.
ROOT = Path(__file__).resolve().parents[2]
#: What :func:`git_commit` says outside a checkout (an installed copy, no git).
NOT_A_CHECKOUT = "not a git checkout"


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit(root: Path | None = None) -> str:
    """The commit (40 hex digits) of the checkout whose top is ``root`` (default :data:`ROOT`),
    followed by " + uncommitted changes" when its tracked files differ from that commit;
    :data:`NOT_A_CHECKOUT` when ``root`` holds no ``.git`` (an installed copy, even one inside
    another repository's folder) or git cannot tell."""
    root = ROOT if root is None else Path(root)
    if not (root / ".git").exists():
        return NOT_A_CHECKOUT
    head = _git(root, "rev-parse", "HEAD")
    if not head:
        return NOT_A_CHECKOUT
    changed = _git(root, "status", "--porcelain", "--untracked-files=no")
    return head + (" + uncommitted changes" if changed else "")
