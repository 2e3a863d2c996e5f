"""The overhead of the Python call on a 45 s jump at 100 Hz, against the CLI's estimate of the
same recording, all in one run (interleaved, so that load on the machine hits every variant
alike; the medians are reported).

    python python/bench/overhead.py [--repeat 7] [--cli target/release/telemark]

Variants, each estimating the same recording with the same options and writing the same files:
- ``cli``: ``telemark estimate`` as a process (its start-up included);
- ``native``: the native module called directly with the path (the Rust library in-process);
- ``path``: ``telemark.estimate(path)``: the native call plus the result objects;
- ``DataFrame``: ``telemark.estimate(df)``: also the columns handed over and parsed as CSV.

The overhead of the Python call is ``DataFrame`` (or ``path``) against ``native``; the CLI is
the reference the issue names.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import telemark
from telemark import _telemark
from telemark._results import read_csv_exactly

REPO = Path(__file__).resolve().parents[2]
DATE = "2026-01-15"
SECONDS = 45.2


def timeit(run, number=20):
    start = time.perf_counter()
    for _ in range(number):
        run()
    return (time.perf_counter() - start) / number


def main():
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--cli", type=Path, default=target / "release" / "telemark")
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix="telemark-bench-"))
    camp = telemark.simulate(work / "camp", athletes=1, jumps=1, seed=3)
    # The simulated recording's first 45 s, its lines as they are.
    lines = camp.recordings.iloc[0].recording.read_text().splitlines(keepends=True)
    kept = [line for line in lines[1:] if float(line.split(",", 1)[0]) < SECONDS]
    path = work / "jump45.csv"
    path.write_text(lines[0] + "".join(kept))
    df = read_csv_exactly(path)
    hill = str(camp.hill)

    variants = {
        "cli": lambda out: subprocess.run(
            [str(args.cli), "estimate", str(path), "--hill", hill, "--date", DATE, "--out", str(out)],
            check=True,
            capture_output=True,
        ),
        "native": lambda out: _telemark.estimate(str(path), hill=hill, date=DATE, out=str(out)),
        "path": lambda out: telemark.estimate(path, hill=hill, date=DATE, out=out),
        "DataFrame": lambda out: telemark.estimate(df, hill=hill, date=DATE, out=out),
    }
    times = {name: [] for name in variants}
    for i in range(args.repeat + 1):
        for name, run in variants.items():
            start = time.perf_counter()
            run(work / f"{name}-{i}")
            if i > 0:  # the first round warms the caches
                times[name].append(time.perf_counter() - start)
    median = {name: statistics.median(t) for name, t in times.items()}
    print(f"45 s jump ({len(df)} samples, phases detected), median of {args.repeat} runs:")
    for name, t in median.items():
        print(f"  {name:<10} {t * 1000:8.1f} ms   (min {min(times[name]) * 1000:.1f} ms)")
    # What the Python layer adds, timed alone (steady, unlike the whole runs' ±5 %): the
    # DataFrame's columns collected, and the result objects built from the native result.
    raw = _telemark.estimate(str(path), hill=hill, date=DATE)[0]
    table = telemark._recording(df)[1]

    def handed_over():
        # The native layer writes the columns as CSV text before it checks the options, so a
        # call without the date times the handover (then the same message as for a path).
        try:
            _telemark.estimate("DataFrame", table, hill=hill)
        except telemark.TelemarkError:
            pass

    parts = {
        "columns collected": lambda: telemark._recording(df),
        "columns as CSV": handed_over,
        "results built": lambda: telemark.Estimate._from_native(raw).parameters,
    }
    for name, run in parts.items():
        t = min(timeit(run) for _ in range(5))
        print(f"  {name:<18} {t * 1000:8.3f} ms = {t / median['native'] * 100:.2f} % of the native call")
    for name in ("path", "DataFrame"):
        print(
            f"overhead of telemark.estimate({name}): "
            f"{(median[name] - median['native']) / median['native'] * 100:+.1f} % of the native call, "
            f"{(median[name] - median['cli']) / median['cli'] * 100:+.1f} % against the CLI"
        )


if __name__ == "__main__":
    main()
