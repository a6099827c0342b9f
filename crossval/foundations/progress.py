"""The command line's progress bar: ``bar(label, done, total)``, the ``progress`` callback every
long step takes (``crossval run``, ``crossval table``, ``crossval oracle export``)."""

from __future__ import annotations

from crossval.foundations.interrupt import check as check_interrupt


class ProgressBar:
    """A one-line progress bar on a terminal; plain lines elsewhere (CI logs)."""

    def __init__(self, stream, width: int = 28):
        self.stream, self.width = stream, width
        self.tty = hasattr(stream, "isatty") and stream.isatty()

    def __call__(self, label: str, done: int, total: int) -> None:
        check_interrupt()  # a step is a safe point: a swallowed Ctrl-C is raised here
        filled = int(self.width * done / max(total, 1))
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} {label}"
        if self.tty:
            self.stream.write("\r" + line.ljust(78)[:78])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
