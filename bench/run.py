"""``make bench``: run every bench/bench_*.py in one process, one after the other.

Each module has ``main()`` that prints its own side-by-side table and returns None or the list of the guards it
failed (e.g. bench_core: the batch kernel below 0.9x the pinned reference kernel); the bench exits 1 if any failed.
Figures are measured here and now; compare the rows of one run, not across runs.
"""

from __future__ import annotations

import importlib.util
import platform
import sys
import time
from pathlib import Path

import numba


def main() -> None:
    here = Path(__file__).resolve().parent
    print(
        f"# bench on {platform.node()}: {platform.processor() or platform.machine()}, "
        f"python {platform.python_version()}, numba threads {numba.get_num_threads()}"
    )
    selected = sys.argv[1:]
    failures = []
    for path in sorted(here.glob("bench_*.py")):
        if selected and path.stem.removeprefix("bench_") not in selected:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        print(f"\n## {path.stem}")
        start = time.perf_counter()
        failures += module.main() or []
        print(f"({path.stem}: {time.perf_counter() - start:.1f} s)")
    for failure in failures:
        print(f"bench: FAILED: {failure}", file=sys.stderr)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
