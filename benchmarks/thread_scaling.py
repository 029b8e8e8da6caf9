"""Thread scaling of the native vector envs: env-steps/s on every core (``num_threads=None``, the
default) against one thread (``num_threads=1``), per id, at a few batch sizes.

Each round times one thread and every core back to back for every id and size; the ratio is the
median of the per-round ratios.  The target (issue #24): two threads at least 1.6 x one.  The
threads share a step's kernel (mech_envs.threads) and the resets' per-row draws run beside it
(next-step autoreset); the Python around it (the output's views, the info) stays on one thread,
which bounds the gain.  Another busy process on the machine
takes the second core away: run it alone.  ``--markdown BENCHMARKS.md`` replaces this benchmark's
section of that file.

    python benchmarks/thread_scaling.py [--repeats 5] [--seconds 0.6] [--markdown BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from throughput import USER_SYSTEMS, machine, replace_section, time_vector  # noqa: E402

import mech_envs  # noqa: E402
from mech_envs import threads  # noqa: E402

BEGIN, END = "<!-- thread_scaling.py begins -->", "<!-- thread_scaling.py ends -->"
TARGET = 1.6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.6, help="length of one timed run")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4096, 16384])
    parser.add_argument("--ids", nargs="*", default=list(mech_envs.ENV_IDS) + list(USER_SYSTEMS))
    parser.add_argument("--markdown", type=Path, help="replace this section of that file")
    args = parser.parse_args(argv)
    for env_id in args.ids:
        if env_id in USER_SYSTEMS:
            __import__(USER_SYSTEMS[env_id])  # registers the id
    cores = threads.available_cores()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_start = os.getloadavg()[0]
    for env_id in args.ids:  # compile or load the kernels first
        time_vector(env_id, 64, 0.05)
    one: dict = {}
    every: dict = {}
    for round_ in range(args.repeats):
        for env_id in args.ids:
            for n in args.sizes:
                one.setdefault((env_id, n), []).append(
                    time_vector(env_id, n, args.seconds, num_threads=1)
                )
                every.setdefault((env_id, n), []).append(
                    time_vector(env_id, n, args.seconds, num_threads=None)
                )
        print(f"round {round_ + 1}/{args.repeats} done", flush=True)
    load_end = os.getloadavg()[0]

    header = " | ".join(f"N = {n}: one thread | {cores} threads | ratio" for n in args.sizes)
    lines = [
        BEGIN,
        "## Thread scaling (benchmarks/thread_scaling.py)",
        "",
        f"Measured {started}: native vector envs, random actions with autoresets, {args.repeats} "
        f"rounds of {args.seconds} s runs; env-steps/s (M) with `num_threads=1` and with the default "
        f"(every core: {cores}, blocks of at least {threads.MIN_ROWS_PER_THREAD} rows); the ratio "
        "is the median of the per-round ratios (target: ≥ "
        f"{TARGET} × one thread). Machine: {machine()}. Load average (1 min) {load_start:.2f} at "
        f"the start and {load_end:.2f} at the end.",
        "",
        f"| id | {header} | ≥ {TARGET} × at N = {args.sizes[0]} |",
        "|---|" + "---|---|---|" * len(args.sizes) + "---|",
    ]
    for env_id in args.ids:
        cells, first = [], None
        for n in args.sizes:
            ratio = statistics.median(a / b for a, b in zip(every[(env_id, n)], one[(env_id, n)]))
            first = ratio if first is None else first
            cells += [
                f"{statistics.median(one[(env_id, n)]) / 1e6:.3f}",
                f"{statistics.median(every[(env_id, n)]) / 1e6:.3f}",
                f"{ratio:.2f}",
            ]
        verdict = "yes" if first >= TARGET else "NO"
        lines.append(f"| {env_id} | " + " | ".join(cells) + f" | {verdict} ({first:.2f}×) |")
    lines.append(END)
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        replace_section(args.markdown, BEGIN, END, text)
        print(f"\nwrote {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
