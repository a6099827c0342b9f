"""How fast Ctrl-C stops ``crossval run`` (not a test).

The behaviour (status 130, one line, no traceback, the previous report intact) is tested by
``tests/test_cli.py::test_ctrl_c_stops_with_one_line_and_the_previous_report_intact`` with a
bound that holds on a loaded machine; the speed a user sees is measured here: the same run
(:data:`tests.test_cli.INTERRUPTED_RUN`, the scenarios in two worker processes) interrupted
``--repeat`` times, each from the moment SIGINT reaches the process group to the process's
exit, with the hypervisor's steal share of the machine while it ran. The README states the
target: within about 2 s.

    python benchmarks/bench_interrupt.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT)]

from _env import cpu_ticks, describe, steal_share  # noqa: E402

from tests.test_cli import INTERRUPTED, interrupt_run  # noqa: E402

TARGET_S = 2.0  #: what the README promises on an idle machine


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(describe())
    times = []
    for k in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            before = cpu_ticks()
            got = interrupt_run(Path(tmp))
            ok = got["returncode"] == 130 and got["rest"].splitlines()[-1:] == [INTERRUPTED]
            times.append(got["stopped_s"])
            print(f"run {k + 1}: stopped in {got['stopped_s']:.2f} s, status "
                  f"{got['returncode']}{'' if ok else ' (NOT the interrupted line)'}, "
                  f"{steal_share(before, cpu_ticks())}")
    print(f"Ctrl-C to exit: min {min(times):.2f} s, median {statistics.median(times):.2f} s, "
          f"max {max(times):.2f} s over {len(times)} runs; target {TARGET_S:.0f} s: "
          f"{'met' if max(times) <= TARGET_S else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
