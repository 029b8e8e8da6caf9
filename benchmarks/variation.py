"""The price of variation: every id's native vector env at N = 4096, plain, with its hard preset's
randomised physics alone (``randomize=``), and with ``challenge="hard"`` (that randomisation, noise,
drops, sticks, delay, failures, pushes, drift), side by side with CartPole's vector env.

Rounds are interleaved (each round times every configuration once, the anchor first) and the
figures are medians of the per-round rates and ratios, so that other processes on the machine
weigh on all of them alike.  ``make bench`` runs it after benchmarks/throughput.py;
``--markdown BENCHMARKS.md`` replaces this benchmark's section of that file.

    python benchmarks/variation.py [--repeats 5] [--seconds 0.6] [--markdown BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import gymnasium as gym  # noqa: E402
from throughput import ANCHOR, machine, replace_section, time_vector  # noqa: E402

import mech_envs  # noqa: E402

#: the speed of the hard challenge against the plain vector env (issue "Variation written once")
TARGET = 0.7
NUM_ENVS = 4096
BEGIN, END = "<!-- variation.py begins -->", "<!-- variation.py ends -->"


def configurations(env_id: str) -> dict[str, dict]:
    """The three ways of running ``env_id`` compared here, as ``gym.make_vec`` keyword arguments."""
    cls = type(gym.make(env_id).unwrapped)
    return {
        "plain": {},
        "randomize (hard ranges)": {"randomize": cls.challenge_ranges.get("hard", {})},
        'challenge="hard"': {"challenge": "hard"},
    }


def measure(ids, repeats: int, seconds: float) -> dict:
    """Per id and configuration: the median rate and the medians of the per-round ratios."""
    rates = {env_id: {name: [] for name in configurations(env_id)} for env_id in ids}
    anchor = []
    for round_ in range(repeats):
        anchor.append(time_vector(ANCHOR, NUM_ENVS, seconds, mode="vector_entry_point"))
        for env_id in ids:
            for name, kwargs in configurations(env_id).items():
                rates[env_id][name].append(time_vector(env_id, NUM_ENVS, seconds, **kwargs))
        print(f"round {round_ + 1}/{repeats} done", file=sys.stderr, flush=True)
    out = {}
    for env_id in ids:
        r = rates[env_id]
        plain = r["plain"]
        out[env_id] = {
            name: (
                statistics.median(values),
                statistics.median(v / a for v, a in zip(values, anchor)),
                statistics.median(v / p for v, p in zip(values, plain)),
            )
            for name, values in r.items()
        }
    return {"anchor": statistics.median(anchor), "ids": out}


def report(result: dict, repeats: int, seconds: float, load: tuple[float, float]) -> str:
    lines = [
        BEGIN,
        "## Variation and challenges (benchmarks/variation.py)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {repeats} interleaved rounds "
        f"of {seconds} s runs, medians; native vector envs at N = {NUM_ENVS}. Machine: {machine()}. "
        f"Load average (1 min) {load[0]:.2f} at the start and {load[1]:.2f} at the end.",
        "",
        f"{ANCHOR}'s vector env (the anchor): {result['anchor'] / 1e6:.2f} M env-steps/s. Ratios: to "
        f"the anchor, and to the same id's plain vector env (target for the hard challenge: ≥ {TARGET}).",
        "",
        "| id | plain (M/s) | × CartPole | randomize (M/s) | × plain | challenge=hard (M/s) | × plain | hard ≥ 0.7 × plain |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for env_id, r in result["ids"].items():
        plain, rand, hard = (
            r["plain"],
            r["randomize (hard ranges)"],
            r['challenge="hard"'],
        )
        lines.append(
            f"| {env_id} | {plain[0] / 1e6:.2f} | {plain[1]:.3f} | {rand[0] / 1e6:.2f} | {rand[2]:.2f} "
            f"| {hard[0] / 1e6:.2f} | {hard[2]:.2f} | {'yes' if hard[2] >= TARGET else 'NO'} |"
        )
    lines += [END]
    return "\n".join(lines)


def main(argv=None) -> int:
    import os

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.6)
    parser.add_argument("--ids", nargs="*", default=list(mech_envs.ENV_IDS))
    parser.add_argument(
        "--markdown", type=Path, help="replace this benchmark's section of this file"
    )
    args = parser.parse_args(argv)
    start_load = os.getloadavg()[0]
    result = measure(args.ids, args.repeats, args.seconds)
    text = report(result, args.repeats, args.seconds, (start_load, os.getloadavg()[0]))
    print(text)
    if args.markdown:
        replace_section(args.markdown, BEGIN, END, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
