"""First use on a cold machine and on a warm one: ``gym.make`` + the first reset and step of each
id in a fresh process, each id with an empty numba cache of its own (so each pays its own compile,
whatever the ids before it compiled), in the three ways a process can meet its kernels:

* **background** (the default, :mod:`mech_envs.background`): the first use steps on the numpy
  driver while another process compiles; the process then steps on until the compiled driver has
  taken over, and that time (from the start of ``gym.make``) and the steps the stand-in ran are
  reported too;
* **wait** (``MECH_ENVS_COMPILE=wait``): the kernels compile in the caller, before the first reset
  returns (what every first use cost before);
* **warm**: the same first use again with the cache that compile filled (a load).

The target (issue #24): a cold first use within 10 s for every id.  One round by default (a cold
compile of every id takes ~15 minutes of the machine); ``--rounds`` takes medians.  Another busy
process on the machine slows the compiles: run it alone.

    python benchmarks/first_use.py [--ids ...] [--rounds 1] [--markdown BENCHMARKS.md]
    python benchmarks/first_use.py --probe ID   # one fresh process's figures, as JSON (the tests')
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # throughput's helpers, imported
# where needed: a probe imports nothing of mech_envs before its clock starts
ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- first_use.py begins -->", "<!-- first_use.py ends -->"
TARGET = 10.0  # s
#: give up stepping on the stand-in after this long (a compile took 14-75 s here: BENCHMARKS.md)
TAKEOVER_LIMIT = 300.0


def probe(env_id: str, module: str | None = None) -> dict:
    """This process's first use of ``env_id`` (``module`` registers it), then steps until the
    compiled driver has taken over in its single env and in a vector env of 4 rows made beside it:
    the seconds each took from before ``import mech_envs``, the stand-in's steps, the first
    observations of both, and numba's compile events in this process after the first use (the
    vector env's first steps and a partial reset after the take-over included)."""
    started = time.perf_counter()
    import gymnasium as gym
    import numpy as np
    from numba.core import event

    import mech_envs  # noqa: F401  (registers the ids)

    if module:
        __import__(module)
    compiled_here: list[str] = []

    class Compiles(event.Listener):
        def on_start(self, e):
            compiled_here.append(str(e.data["dispatcher"]))

        def on_end(self, e):
            pass

    env = gym.make(env_id)
    actions = np.random.default_rng(1).uniform(-1, 1, (400, env.action_space.shape[0]))
    observations = [env.reset(seed=3)[0].tolist(), env.step(actions[0])[0].tolist()]
    first_use = time.perf_counter() - started
    event.register("numba:compile", Compiles())
    envs = gym.make_vec(env_id, num_envs=4)
    batch = np.broadcast_to(actions[:, None], (400, 4, actions.shape[1]))
    vector_observations = [envs.reset(seed=3)[0].tolist(), envs.step(batch[0])[0].tolist()]
    drivers = (lambda: env.unwrapped._compiled, lambda: envs.unwrapped.episodes.compiled)
    stood_in = [driver().stands_in_for is not None for driver in drivers]
    steps, deadline = 1, time.monotonic() + TAKEOVER_LIMIT
    while any(d().stands_in_for is not None for d in drivers) and time.monotonic() < deadline:
        if any(env.step(actions[steps % 400])[2:4]):
            env.reset()
        envs.step(batch[steps % 400])
        steps += 1
    taken_over = time.perf_counter() - started
    envs.reset(options={"reset_mask": np.array([True, False, True, False])})
    envs.step(batch[0])
    return {
        "first_use_s": first_use,
        "stood_in": stood_in[0],
        "vector_stood_in": stood_in[1],
        "compiled": all(bool(d().releases_gil) for d in drivers),
        "taken_over_s": taken_over,
        "stand_in_steps": steps - 1,
        "observations": observations,
        "vector_observations": vector_observations,
        "compiled_here": compiled_here,
    }


def run_probe(env_id: str, cache, mode: str = "background", fast: str = "1") -> dict:
    """:func:`probe` in a fresh process with numba's cache (and the toolkit's) in ``cache``."""
    from throughput import USER_SYSTEMS

    environment = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "NUMBA_CACHE_DIR": str(cache),
        "MECH_ENVS_CACHE": str(cache),
        "MECH_ENVS_COMPILE": mode,
        "MECH_ENVS_FAST": fast,
    }
    module = USER_SYSTEMS.get(env_id)
    result = subprocess.run(
        [sys.executable, __file__, "--probe", env_id, *([module] if module else [])],
        capture_output=True,
        text=True,
        env=environment,
        cwd=ROOT,
        timeout=TAKEOVER_LIMIT + 300,
    )
    if result.returncode:
        raise RuntimeError(f"{env_id} ({mode}): {result.stderr.strip()[-2000:]}")
    return json.loads(result.stdout.splitlines()[-1])


def measure(env_id: str) -> dict:
    """One round of the three first uses of ``env_id`` (module docstring)."""
    with tempfile.TemporaryDirectory() as background, tempfile.TemporaryDirectory() as waited:
        cold = run_probe(env_id, background)
        wait = run_probe(env_id, waited, mode="wait")
        warm = run_probe(env_id, waited)
    return {
        "background": cold["first_use_s"],
        "takeover": cold["taken_over_s"] if cold["stood_in"] else None,
        "stand_in_steps": cold["stand_in_steps"],
        "wait": wait["first_use_s"],
        "warm": warm["first_use_s"],
        "warm_stood_in": warm["stood_in"],
    }


def main(argv=None) -> int:
    from throughput import USER_SYSTEMS, machine, replace_section

    import mech_envs

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ids", nargs="*", default=list(mech_envs.ENV_IDS) + list(USER_SYSTEMS))
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--markdown", type=Path, help="replace this section of that file")
    args = parser.parse_args(argv)
    started, load_start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    rows = []
    for i, env_id in enumerate(args.ids, 1):
        rounds = [measure(env_id) for _ in range(args.rounds)]

        def median(key, rounds=rounds):
            values = [r[key] for r in rounds if r[key] is not None]
            return statistics.median(values) if values else None

        row = {
            key: median(key) for key in ("background", "takeover", "stand_in_steps", "wait", "warm")
        }
        row["warm_stood_in"] = any(r["warm_stood_in"] for r in rounds)
        rows.append((env_id, row))
        print(
            f"[{i}/{len(args.ids)}] {env_id}: first use {row['background']:.2f} s (background), "
            f"compiled from {row['takeover'] or 0:.1f} s; {row['wait']:.2f} s waiting; warm "
            f"{row['warm']:.2f} s",
            flush=True,
        )
    lines = [
        BEGIN,
        "## First use (benchmarks/first_use.py)",
        "",
        f"Measured {started}: `gym.make` + the first reset and step of each id in a fresh process (from before "
        "`import mech_envs`, about 0.4 s of it), each id with an empty numba cache of its own, "
        f"{args.rounds} round(s) (medians). *Background* is the default (`mech_envs.background`: the "
        "numpy driver stands in while another process compiles); *compiled from* is when the compiled driver "
        "took over in that process, stepping all along, and how many steps the stand-in ran; *waiting* "
        "compiles in the caller (`MECH_ENVS_COMPILE=wait`, every first use before); *warm* loads the "
        f"cache that compile filled. Target: ≤ {TARGET:.0f} s cold. Machine: {machine()}. Load average "
        f"(1 min) {load_start:.2f} at the start and {os.getloadavg()[0]:.2f} at the end.",
        "",
        "| id | first use, cold (background) | compiled from | steps on the stand-in | first use, cold (waiting) | first use, warm | ≤ 10 s cold |",
        "|---|---|---|---|---|---|---|",
    ]
    for env_id, row in rows:
        takeover = "—" if row["takeover"] is None else f"{row['takeover']:.1f} s"
        lines.append(
            f"| {env_id} | {row['background']:.2f} s | {takeover} | {row['stand_in_steps']:,.0f} | "
            f"{row['wait']:.2f} s | {row['warm']:.2f} s{' (stood in)' if row['warm_stood_in'] else ''} | "
            f"{'yes' if row['background'] <= TARGET else 'NO'} |"
        )
    lines.append(END)
    text = "\n".join(lines)
    print("\n" + text)
    if args.markdown:
        replace_section(args.markdown, BEGIN, END, text)
        print(f"\nwrote {args.markdown}")
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--probe"]:
        print(json.dumps(probe(*sys.argv[2:4])))
    else:
        sys.exit(main())
