"""Throughput of every mech_envs id, as ratios to Gymnasium's CartPole-v1 measured in the same run.

For every registered id (default dt and substeps, random actions in [-1, 1], episodes reset as they
end): single-env steps/s through ``gym.make`` (all its wrappers), the native vector env
(``vector_entry_point``) at N = 1024 and 4096, Gymnasium's ``SyncVectorEnv`` at N = 1024, and the
resident memory of a vector env of N = 65,536 (a fresh process each).  Each figure is the median
of ``--repeats`` timed runs; the anchors (CartPole-v1 through ``gym.make`` and its own
``CartPoleVectorEnv``) are timed in every round, interleaved with ours, and each ratio is the
median of the per-round ratios, so that load from other processes hits both sides alike.

    python benchmarks/throughput.py                      # the table (make bench)
    python benchmarks/throughput.py --markdown BENCHMARKS.md
    python benchmarks/throughput.py --quick              # a smoke run: few repeats, short timings

Timings are not tests: nothing here fails; the target column only reports.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import textwrap
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# speeds of the compiled driver: kernels compiled before the clocks start, never the numpy stand-in
# of a first use (mech_envs.background; benchmarks/first_use.py measures that)
os.environ.setdefault("MECH_ENVS_COMPILE", "wait")

import gymnasium as gym  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402

import mech_envs  # noqa: E402
from mech_envs import fast  # noqa: E402
from mech_envs.envs.compiled import NO_PUSH  # noqa: E402

ANCHOR = "CartPole-v1"
# for scale, not a target: Gymnasium's own RK4 env (one numpy RK4 step per env step), timed like ours
REFERENCE = "Acrobot-v1"
# the issues' targets, as fractions of CartPole's: single env through gym.make, vector env at N = 4096
# the gravitation tasks of three bodies (ThreeBody*, LyapunovOrbit: the Earth-Moon CR3BP flown as
# three bodies, LagrangeTriangle) 0.03
VECTOR_TARGET = {
    "ThreeBody": 0.03,
    "LyapunovOrbit": 0.03,
    "LagrangeTriangle": 0.03,
    "examples/": 0.05,
}
VECTOR_TARGET_DEFAULT = 0.10
SINGLE_TARGET = {"examples/": 0.5}
SINGLE_TARGET_DEFAULT = 0.7
# users' own systems from T and V (examples/, registered on import), measured beside the built-ins
USER_SYSTEMS = {
    "examples/DoublePendulum-v0": "examples.double_pendulum",
    "examples/AcrobotFromTV-v0": "examples.acrobot",
    "examples/DoublePendulumOnCart-v0": "examples.double_pendulum_on_cart",
}


def vector_target(env_id: str) -> float:
    return next((v for k, v in VECTOR_TARGET.items() if k in env_id), VECTOR_TARGET_DEFAULT)


def single_target(env_id: str) -> float:
    return next((v for k, v in SINGLE_TARGET.items() if k in env_id), SINGLE_TARGET_DEFAULT)


def replace_section(path: Path, begin: str, end: str, text: str) -> None:
    """Put ``text`` (which starts with ``begin`` and ends with ``end``) in place of the file's
    section between those markers, or at its end where it has none: how the benchmarks that own a
    section of BENCHMARKS.md (variation, thread scaling, soak) write it."""
    old = path.read_text() if path.exists() else ""
    if begin in old and end in old:
        new = old[: old.index(begin)] + text + old[old.index(end) + len(end) :]
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    path.write_text(new)


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{model}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}; Python {platform.python_version()}, "
        f"numpy {np.__version__}, gymnasium {gym.__version__}, numba {numba.__version__}"
    )


def actions_for(space, count: int, seed: int = 0) -> list[np.ndarray]:
    space.seed(seed)
    return [space.sample() for _ in range(count)]


def time_single(env_id: str, seconds: float) -> float:
    """Steps/s of one env through gym.make (TimeLimit, OrderEnforcing, PassiveEnvChecker)."""
    env = gym.make(env_id)
    env.reset(seed=0)
    actions = actions_for(env.action_space, 256)
    steps, start = 0, time.perf_counter()
    while True:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed


def time_vector(
    env_id: str,
    num_envs: int,
    seconds: float,
    mode: str = "vector_entry_point",
    min_steps: int = 3,
    **env_kwargs,
) -> float:
    """Env-steps/s (num_envs x steps / s) of a vector env; autoreset handles episode ends."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **env_kwargs)
    envs.reset(seed=0)
    actions = actions_for(envs.action_space, 8)
    envs.step(actions[0])  # first call outside the timing (lazy allocations)
    steps, start = 0, time.perf_counter()
    while True:
        envs.step(actions[steps % len(actions)])
        steps += 1
        elapsed = time.perf_counter() - start
        if steps >= min_steps and elapsed >= seconds:
            envs.close()
            return num_envs * steps / elapsed


# VmHWM (this process's peak RSS, in KiB), not getrusage's ru_maxrss: Linux carries ru_maxrss over
# from the parent at fork and keeps it over exec, so a child of a large benchmark process reported
# the parent's size (980 MiB for every id, imports "alone" included, in a run of 2026-12-24)
MEMORY_SCRIPT = """
import importlib, sys, time
import gymnasium as gym, numpy as np, mech_envs
def peak():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
if len(sys.argv) > 3:  # a user's system: the module that registers it
    importlib.import_module(sys.argv[3])
before = peak()
envs = gym.make_vec(sys.argv[1], num_envs=int(sys.argv[2]))
envs.reset(seed=0)
envs.action_space.seed(0)
start = time.perf_counter()
for _ in range(5):
    envs.step(envs.action_space.sample())
rate = 5 * int(sys.argv[2]) / (time.perf_counter() - start)
print(peak(), before, rate)
"""


def memory(env_id: str, num_envs: int) -> tuple[float, float, float]:
    """Peak resident MiB of a fresh process holding a stepped vector env, that of the imports alone, and its rate."""
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            MEMORY_SCRIPT,
            env_id,
            str(num_envs),
            *([USER_SYSTEMS[env_id]] if env_id in USER_SYSTEMS else []),
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    peak, before, rate = out.stdout.split()
    return int(peak) / 1024, int(before) / 1024, float(rate)


def physics_rates(env_id: str, num_envs: int = 4096, seconds: float = 0.3) -> tuple[float, float]:
    """Rows/s of the physics alone (one control step of every row) on the fast path and the reference path."""
    envs = gym.make_vec(env_id, num_envs=num_envs)
    envs.reset(seed=0)
    task, states = envs.task, envs.states
    controls = task.physical_control(np.zeros((num_envs, task.action_dim)), states)
    out = []
    for integrate in (task.system.integrate, task.system.integrate_reference):
        integrate(states, controls, task.dt, task.substeps)
        calls, start = 0, time.perf_counter()
        while calls < 2 or time.perf_counter() - start < seconds:
            integrate(states, controls, task.dt, task.substeps)
            calls += 1
        out.append(num_envs * calls / (time.perf_counter() - start))
    return out[0], out[1]


def ppo_rates(env_id: str, n_envs: int = 8, steps: int = 8192) -> list[tuple[str, float, float]]:
    """SB3 PPO end to end (collection + learning, one torch thread) and the vec env alone, env-steps/s:
    DummyVecEnv of gym.make envs against mech_envs.make_sb3_vec_env."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    out = []
    for name, make in (
        ("DummyVecEnv of gym.make", lambda: make_vec_env(env_id, n_envs, seed=0)),
        (
            "mech_envs.make_sb3_vec_env",
            lambda: mech_envs.make_sb3_vec_env(env_id, n_envs, seed=0, monitor=True),
        ),
    ):
        venv = make()
        model = PPO(
            "MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=4, seed=0, device="cpu"
        )
        model.learn(2048)
        start = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        learn = steps / (time.perf_counter() - start)
        venv.reset()
        actions = [
            np.stack([venv.action_space.sample() for _ in range(n_envs)]) for _ in range(200)
        ]
        start = time.perf_counter()
        for a in actions:
            venv.step(a)
        out.append((name, learn, n_envs * len(actions) / (time.perf_counter() - start)))
    return out


def step_breakdown(env_id: str, number: int = 2000) -> dict[str, float]:
    """µs of the parts of one single-env step (each part timed alone, warm): what the compiled step
    costs, and for comparison the same step on the numpy reference driver (over the same compiled physics)."""
    env = gym.make(env_id)
    env.reset(seed=0)
    task = env.unwrapped
    state, action = task.state, np.zeros(task.action_dim)
    control = task.physical_control(action, state)
    compiled = task._compiled
    reference = gym.make(env_id).unwrapped
    fast.ENABLED = (
        False  # this instance's episode runs on the numpy reference driver (over the fast physics)
    )
    try:
        reference.reset(seed=0)
    finally:
        fast.ENABLED = True
    parts = {
        "physics alone, fast path": lambda: task.system.integrate(
            state, control, task.dt, task.substeps
        ),
        "physics alone, numpy reference": lambda: task.system.integrate_reference(
            state, control, task.dt, task.substeps
        ),
    }
    if compiled is not None:
        layout = compiled.layout
        rows = [
            task._state_rows.copy(),
            task._memory_rows.copy(),
            task._start_rows.copy(),
            action.reshape(1, -1),
        ]
        numbers = np.empty((layout.width, 1))
        parts["compiled step kernel (all of a step's numbers)"] = lambda: compiled.step(
            *rows, NO_PUSH, compiled.parameters, numbers
        )
        parts["its numbers as the step's values and info dict"] = lambda: layout.single(numbers)
    parts["MechEnv.step"] = lambda: task.step(action)
    parts["MechEnv.reset"] = lambda: task.reset()
    parts["MechEnv.step on the numpy reference driver"] = lambda: reference.step(action)
    out = {}
    for name, f in parts.items():
        f()
        n = max(number // 20, 20) if "reference" in name else number
        out[name] = (
            min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6
        )  # min: the least disturbed run
    wrapped = lambda: env.step(action)  # noqa: E731
    wrapped()
    out["gym.make wrappers (on top of MechEnv.step)"] = (
        min(timeit.repeat(wrapped, number=number, repeat=5)) / number * 1e6 - out["MechEnv.step"]
    )
    return out


def fmt(rate: float) -> str:
    if rate >= 1e6:
        return f"{rate / 1e6:.2f} M"
    if rate >= 1e3:
        return f"{rate / 1e3:.1f} k"
    return f"{rate:.0f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.6, help="length of one timed run")
    parser.add_argument(
        "--ids",
        nargs="*",
        default=list(mech_envs.ENV_IDS) + list(USER_SYSTEMS),
        help="ids to measure (default: every registered id, then the users' systems of examples/)",
    )
    parser.add_argument("--memory-envs", type=int, default=65_536)
    parser.add_argument("--quick", action="store_true", help="2 repeats of 0.15 s, no memory runs")
    parser.add_argument("--markdown", type=Path, help="also write the report to this file")
    args = parser.parse_args(argv)
    for env_id in args.ids:
        if env_id in USER_SYSTEMS:
            __import__(USER_SYSTEMS[env_id])  # registers the id
    if args.quick:
        args.repeats, args.seconds = 2, 0.15
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_start = os.getloadavg()
    print(
        f"machine: {machine()}\nfast path: {'numba' if fast.ENABLED else 'off (reference numpy)'}; load average at start {load_start[0]:.2f}",
        flush=True,
    )

    # one round = every configuration once, anchors interleaved with the ids
    configs = [("single", None), ("vector", 1024), ("vector", 4096), ("sync", 1024)]
    rates: dict[tuple[str, str, int | None], list[float]] = {}
    ratios: dict[tuple[str, str, int | None], list[float]] = {}

    def measure(env_id, kind, n):
        if kind == "single":
            return time_single(env_id, args.seconds)
        if kind == "vector":  # ours on one thread (benchmarks/thread_scaling.py: every core)
            if env_id == ANCHOR:
                return time_vector(env_id, n, args.seconds)
            return time_vector(env_id, n, args.seconds, num_threads=1)
        return time_vector(env_id, n, args.seconds, mode="sync", min_steps=2)

    for env_id in args.ids:  # warm-up: compile/load kernels, import everything
        time_single(env_id, 0.05)
        time_vector(env_id, 64, 0.05)
    for round_ in range(args.repeats):
        for env_id in args.ids:
            for kind, n in configs:
                anchor_kind = (
                    "vector" if kind == "vector" else "single" if kind == "single" else "sync"
                )
                anchor = measure(ANCHOR, "vector" if anchor_kind == "vector" else anchor_kind, n)
                ours = measure(env_id, kind, n)
                rates.setdefault((ANCHOR, kind, n), []).append(anchor)
                rates.setdefault((env_id, kind, n), []).append(ours)
                ratios.setdefault((env_id, kind, n), []).append(ours / anchor)
        anchor, reference = measure(ANCHOR, "single", None), measure(REFERENCE, "single", None)
        rates.setdefault((REFERENCE, "single", None), []).append(reference)
        ratios.setdefault((REFERENCE, "single", None), []).append(reference / anchor)
        print(f"round {round_ + 1}/{args.repeats} done", flush=True)

    med = {k: statistics.median(v) for k, v in rates.items()}
    rmed = {k: statistics.median(v) for k, v in ratios.items()}
    # vector vs SyncVectorEnv of the same id (both N = 1024), per round
    vs_sync = {
        env_id: statistics.median(
            [v / s for v, s in zip(rates[(env_id, "vector", 1024)], rates[(env_id, "sync", 1024)])]
        )
        for env_id in args.ids
    }

    lines = []
    lines.append(
        "| id | single (gym.make) | ratio | vector N=1024 | ratio | vector N=4096 | ratio | SyncVectorEnv N=1024 | ratio | vector / sync (N=1024) |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    lines.append(
        f"| {ANCHOR} (anchor) | {fmt(med[(ANCHOR, 'single', None)])} | 1 | {fmt(med[(ANCHOR, 'vector', 1024)])} | 1 | "
        f"{fmt(med[(ANCHOR, 'vector', 4096)])} | 1 | {fmt(med[(ANCHOR, 'sync', 1024)])} | 1 | "
        f"{med[(ANCHOR, 'vector', 1024)] / med[(ANCHOR, 'sync', 1024)]:.0f} |"
    )
    lines.append(
        f"| {REFERENCE} (Gymnasium's RK4 env, for scale) | {fmt(med[(REFERENCE, 'single', None)])} | "
        f"{rmed[(REFERENCE, 'single', None)]:.3f} | | | | | | | |"
    )
    for env_id in args.ids:
        cells = []
        for kind, n in configs:
            cells += [fmt(med[(env_id, kind, n)]), f"{rmed[(env_id, kind, n)]:.3f}"]
        lines.append(f"| {env_id} | " + " | ".join(cells) + f" | {vs_sync[env_id]:.0f} |")
    table = "\n".join(lines)

    targets = [
        "| id | single ≥ target × CartPole | vector N=4096 ≥ target × CartPole's | vector ≥ 20 × sync (N=1024) | memory N=65,536 < 1 GiB |",
        "|---|---|---|---|---|",
    ]
    mem_lines = []
    mem = {}
    if not args.quick:
        for env_id in args.ids:
            peak, base, rate = memory(env_id, args.memory_envs)
            mem[env_id] = peak
            mem_lines.append(f"| {env_id} | {peak:.0f} MiB | {base:.0f} MiB | {fmt(rate)} |")
    for env_id in args.ids:
        single, vector = rmed[(env_id, "single", None)], rmed[(env_id, "vector", 4096)]
        t = vector_target(env_id)
        memory_cell = (
            "not measured"
            if env_id not in mem
            else f"{'yes' if mem[env_id] < 1024 else 'NO'} ({mem[env_id]:.0f} MiB)"
        )
        ts = single_target(env_id)
        targets.append(
            f"| {env_id} | {'yes' if single >= ts else 'NO'} ({single:.3f} vs {ts}) | {'yes' if vector >= t else 'NO'} ({vector:.3f} vs {t}) | "
            f"{'yes' if vs_sync[env_id] >= 20 else 'NO'} ({vs_sync[env_id]:.0f}×) | {memory_cell} |"
        )
    physics = {env_id: physics_rates(env_id) for env_id in args.ids}
    physics_lines = [
        "| id | fast path | numpy reference | speed-up | whole vector env step (from the table above) |",
        "|---|---|---|---|---|",
    ]
    physics_lines += [
        f"| {env_id} | {fmt(f)} | {fmt(r)} | {f / r:.0f}× | {fmt(med[(env_id, 'vector', 4096)])} |"
        for env_id, (f, r) in physics.items()
    ]
    breakdown = {env_id: step_breakdown(env_id) for env_id in args.ids}
    cart = gym.make(ANCHOR)
    cart.reset(seed=0)
    cart_raw = (
        min(timeit.repeat(lambda: cart.unwrapped.step(0), number=20000, repeat=5)) / 20000 * 1e6
    )
    cart_wrapped = min(timeit.repeat(lambda: cart.step(0), number=20000, repeat=5)) / 20000 * 1e6
    parts = list(dict.fromkeys(part for b in breakdown.values() for part in b))
    breakdown_lines = [
        "| part (µs) | " + " | ".join(args.ids) + " |",
        "|---|" + "---|" * len(args.ids),
    ]
    for part in parts:
        breakdown_lines.append(
            f"| {part} | "
            + " | ".join(
                f"{breakdown[i][part]:.1f}" if part in breakdown[i] else "" for i in args.ids
            )
            + " |"
        )
    sb3_lines = []
    if not args.quick:
        sb3_id = args.ids[0]
        sb3_lines = [
            f"| {sb3_id}, 8 envs | PPO (collect + learn) | the vec env alone |",
            "|---|---|---|",
        ]
        sb3_lines += [
            f"| {name} | {fmt(learn)} | {fmt(alone)} |" for name, learn, alone in ppo_rates(sb3_id)
        ]
    load_end = os.getloadavg()

    report = [
        f"Measured {started} by `python benchmarks/throughput.py` (`make bench`): {args.repeats} rounds of {args.seconds} s runs, medians.",
        "",
        f"Machine: {machine()}.",
        "",
        f"Load average (1 min) {load_start[0]:.2f} at the start and {load_end[0]:.2f} at the end: other processes shared the "
        "cores, which is why the anchors are timed in every round, interleaved, and the ratios are medians of per-round ratios.",
        "",
        f"Fast path: {'numba kernels (mech_envs.fast)' if fast.ENABLED else 'off: the reference numpy path'}; "
        "one core (`num_threads=1`; on every core: the thread-scaling section below).",
        "",
        "Steps/s (env-steps/s for vector envs); ratio = ours / CartPole-v1's same configuration "
        "(single: `gym.make`; vector: its `vector_entry_point`; sync: `SyncVectorEnv`).",
        "",
        table,
        "",
        "Targets (the built-ins: single ≥ 0.7, vector ≥ 0.10 (three-body, LyapunovOrbit 0.03); users' systems from T and V: single ≥ 0.5, vector ≥ 0.05):",
        "",
        "\n".join(targets),
    ]
    if mem_lines:
        report += [
            "",
            f"Memory of a native vector env with N = {args.memory_envs:,} after reset and 5 steps (peak RSS of a fresh process; "
            "the imports alone take the second column):",
            "",
            "| id | peak RSS | of which imports | env-steps/s at that N |",
            "|---|---|---|---|",
            "\n".join(mem_lines),
        ]
    report += [
        "",
        "The physics alone at N = 4096 (one control step of every row: `System.integrate` on the fast path, "
        "`System.integrate_reference` in numpy; rows/s), against the whole vector env step:",
        "",
        "\n".join(physics_lines),
    ]
    report += [
        "",
        "Where a single-env step goes (µs, each part timed alone, the fastest of 5 runs).  `MechEnv.step` is the compiled "
        "driver's kernel (control, the fast path's physics, reward, memory, termination, invariants, observation: the task's "
        "formulas, `mech_envs/envs/task.py`) plus turning its numbers into the step's values and info dict; `MechEnv.reset` is "
        "the draws plus the compiled start; the last rows are the same step on the numpy reference driver and "
        f"Gymnasium's wrappers.  For scale, CartPole-v1's whole step takes {cart_raw:.1f} µs unwrapped and {cart_wrapped:.1f} µs "
        "through gym.make:",
        "",
        "\n".join(breakdown_lines),
    ]
    if sb3_lines:
        report += [
            "",
            "SB3 PPO end to end (n_steps 256, batch 256, 4 epochs, one torch thread, 8192 steps after 2048 of "
            "warm-up; env-steps/s): with the env this fast the learner is the bottleneck.",
            "",
            "\n".join(sb3_lines),
        ]
    text = "\n".join(report)
    print("\n" + text)
    if args.markdown:
        # the sections the other benchmarks own (replace_section) stay, after this report
        old = args.markdown.read_text() if args.markdown.exists() else ""
        owned = re.findall(r"<!-- \S+ begins -->.*?<!-- \S+ ends -->", old, flags=re.DOTALL)
        args.markdown.write_text(
            "# Benchmarks\n\n" + textwrap.dedent(text) + "".join(f"\n\n{o}" for o in owned) + "\n"
        )
        print(f"\nwrote {args.markdown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
