"""A soak: 10⁸ steps of a native vector env with random actions and resets, its memory sampled.

Each id runs in a process of its own (so that one id's allocations do not count in the next's):
``gym.make_vec(id, num_envs=N)`` (the native vector env), fresh uniform random actions every step,
Gymnasium's autoresets at every episode end (next-step), and every ``--reset-every`` steps a reset
of all rows with new seeds.  The resident set size (``VmRSS`` of ``/proc/self/status``) is read at
the start (after the first step), after a warm-up (the first 2 % of the steps: lazy allocations,
numba's dispatchers, numpy's caches), and at ``--samples`` points along the way.  The memory holds
flat when the last sample exceeds the warm-up one by less than ``--tolerance-mib``: the exit code is
1 otherwise.  ``make bench`` runs it after benchmarks/throughput.py.

    python benchmarks/soak.py [--ids ID ...] [--steps 1e8] [--num-envs 4096] [--markdown BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

#: a rigid-body id and a gravitation one (the two families of physics kernels)
IDS = ("mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0")
BEGIN, END = "<!-- soak.py begins -->", "<!-- soak.py ends -->"
MIB = 1024 * 1024


def rss_bytes() -> int:
    """This process's resident set size now (``VmRSS``), in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def soak(env_id: str, steps: int, num_envs: int, samples: int, reset_every: int, seed: int = 0):
    """Run ``env_id``'s vector env for ``steps`` env-steps (rounded up to whole vector steps):
    the memory samples ``[(env_steps, rss_bytes, seconds)]``, the episodes ended, the wall time."""
    import gymnasium as gym
    import numpy as np

    import mech_envs  # noqa: F401  (registers the ids)

    envs = gym.make_vec(env_id, num_envs=num_envs)  # the native vector env (vector_entry_point)
    rng = np.random.default_rng(seed)
    low, high = envs.action_space.low, envs.action_space.high
    vector_steps = -(-steps // num_envs)
    every = max(1, vector_steps // samples)
    warm = max(1, vector_steps // 50)
    envs.reset(seed=seed)
    start = time.perf_counter()
    trace, episodes, resets = [], 0, 1
    for t in range(1, vector_steps + 1):
        _, _, terminated, truncated, _ = envs.step(rng.uniform(low, high))
        episodes += int(np.count_nonzero(terminated | truncated))
        if t % reset_every == 0:
            envs.reset(seed=seed + t)
            resets += 1
        if t == 1 or t == warm or t % every == 0 or t == vector_steps:
            trace.append((t * num_envs, rss_bytes(), time.perf_counter() - start))
    envs.close()
    return {
        "id": env_id,
        "num_envs": num_envs,
        "steps": vector_steps * num_envs,
        "warm_steps": warm * num_envs,
        "episodes": episodes,
        "full_resets": resets,
        "trace": trace,
        "wall_s": time.perf_counter() - start,
    }


def summary(result: dict) -> dict:
    """Start, warm-up, middle, end and peak RSS (MiB) of a soak, and the growth after the warm-up."""
    trace = result["trace"]
    by_steps = {s: r for s, r, _ in trace}
    warm = by_steps[result["warm_steps"]]
    middle = min(trace, key=lambda e: abs(e[0] - result["steps"] / 2))[1]
    end = trace[-1][1]
    return {
        "start": trace[0][1] / MIB,
        "warm": warm / MIB,
        "middle": middle / MIB,
        "end": end / MIB,
        "peak": max(r for _, r, _ in trace) / MIB,
        "growth": (end - warm) / MIB,
        "second_half": (end - middle) / MIB,  # a leak grows on; a cache that fills up does not
    }


def report(results, tolerance: float, load: tuple[float, float]) -> str:
    from throughput import machine

    lines = [
        BEGIN,
        f"## Soak: memory over {results[0]['steps']:,} vector env steps (benchmarks/soak.py)",
        "",
        f"Measured {results[-1]['measured']}: native vector envs, random "
        "actions, autoresets at every episode end and a reset of all rows every "
        f"{results[0]['reset_every']} steps; RSS (`VmRSS`) in MiB, each id in a process of its own. "
        f"Machine: {machine()}. Load average (1 min) {load[0]:.2f} at the start and {load[1]:.2f} "
        "at the end.",
        "",
        "| id | N | env-steps | episodes ended | RSS start | after warm-up (2 %) | middle | end | "
        f"peak | end − warm-up | end − middle | flat (< {tolerance:g} MiB) | wall (s) | M steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        s = summary(r)
        lines.append(
            f"| {r['id']} | {r['num_envs']} | {r['steps']:,} | {r['episodes']:,} | {s['start']:.1f} "
            f"| {s['warm']:.1f} | {s['middle']:.1f} | {s['end']:.1f} | {s['peak']:.1f} "
            f"| {s['growth']:+.1f} | {s['second_half']:+.1f} "
            f"| {'yes' if s['growth'] < tolerance else 'NO'} "
            f"| {r['wall_s']:.0f} | {r['steps'] / r['wall_s'] / 1e6:.2f} |"
        )
    lines += [END]
    return "\n".join(lines)


def main(argv=None) -> int:
    from training.arguments import positive_float, positive_int

    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Example: python benchmarks/soak.py --steps 1e6 (a quick look)",
    )
    parser.add_argument("--ids", nargs="+", default=list(IDS))
    parser.add_argument("--steps", type=positive_int, default=10**8, help="env-steps per id")
    parser.add_argument("--num-envs", type=positive_int, default=4096)
    parser.add_argument("--samples", type=positive_int, default=20, help="RSS samples per id")
    parser.add_argument(
        "--reset-every", type=positive_int, default=5000, help="vector steps between full resets"
    )
    parser.add_argument("--tolerance-mib", type=positive_float, default=32.0)
    parser.add_argument(
        "--markdown", type=Path, help="replace this benchmark's section of this file"
    )
    parser.add_argument("--json", type=Path, help="also write the samples here")
    parser.add_argument("--child", help=argparse.SUPPRESS)  # one id, in this process: JSON out
    args = parser.parse_args(argv)
    if args.child:
        result = soak(args.child, args.steps, args.num_envs, args.samples, args.reset_every)
        print(json.dumps(result))
        return 0
    start_load = os.getloadavg()[0]
    results = []
    for env_id in args.ids:
        child = [sys.executable, __file__, "--child", env_id, "--steps", str(args.steps)]
        child += ["--num-envs", str(args.num_envs), "--samples", str(args.samples)]
        child += ["--reset-every", str(args.reset_every)]
        done = subprocess.run(child, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return done.returncode
        result = json.loads(done.stdout.strip().splitlines()[-1])
        result["reset_every"] = args.reset_every
        result["measured"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        results.append(result)
        s = summary(result)
        print(
            f"{env_id}: {result['steps']:.3g} steps in {result['wall_s']:.0f} s, RSS "
            f"{s['start']:.1f} -> {s['warm']:.1f} (warm) -> {s['middle']:.1f} -> {s['end']:.1f} MiB",
            file=sys.stderr,
            flush=True,
        )
    text = report(results, args.tolerance_mib, (start_load, os.getloadavg()[0]))
    print(text)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    if args.markdown:
        from throughput import replace_section

        replace_section(args.markdown, BEGIN, END, text)
    flat = all(summary(r)["growth"] < args.tolerance_mib for r in results)
    return 0 if flat else 1


if __name__ == "__main__":
    raise SystemExit(main())
