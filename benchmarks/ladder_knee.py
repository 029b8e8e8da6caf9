"""Where the classical law starts to fail: each task's reference against a cut actuator bound.

For every ladder, the reference of its -Noisy-v0 rung (the classical controller told each
episode's physics, acting on the corrupted observation: mech_envs.ladders.references) runs the
test split's 50 seeded episodes with the task's actuator bound (``mech_envs.registration.ACTUATORS``)
cut to a fraction of its nominal value.  The knee is the smallest fraction at which the reference
still succeeds on >= 90 % of them, and every larger fraction does too: the ladders' top rung
(``-Weak-v0``) sits there, the hardest the law shows solvable.  Writes benchmarks/ladder_knee.json
and the figure docs/_static/ladder_knee.png, and prints the table.

    python benchmarks/ladder_knee.py [--tasks IntermediateAxis ...] [--episodes 50]
        [--fractions 1 0.7 ...] [--plot]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import mech_envs  # noqa: E402
from mech_envs import ladders  # noqa: E402
from mech_envs.registration import ACTUATORS  # noqa: E402

FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.12, 0.08)
#: the success rate the top rung's reference must keep on its test split (issue: >= 90 %)
SOLVED = 0.9
RECORD = ROOT / "benchmarks" / "ladder_knee.json"
FIGURE = ROOT / "docs" / "_static" / "ladder_knee.png"


def nominal_bound(env_id: str, argument: str) -> float:
    """The actuator bound of ``env_id`` at its arguments (HeavyTop derives its own: 0.2 M g R)."""
    env = gym.make(env_id).unwrapped
    value = env.nominal_value(argument)
    return float(getattr(env, argument) if value is None else value)


def knee(successes: dict[float, float]) -> float | None:
    """The smallest fraction whose success and every larger fraction's reach :data:`SOLVED`."""
    best = None
    for fraction in sorted(successes, reverse=True):
        if successes[fraction] < SOLVED:
            break
        best = fraction
    return best


def sweep(tasks, episodes: int, fractions=FRACTIONS) -> dict:
    """Each task's reference success at each fraction of its bound; each task's entry written to
    :data:`RECORD` as soon as it is measured (a long sweep keeps what it has)."""
    out = {}
    for task in tasks:
        noisy = mech_envs.LADDERS[task][2]
        argument = ACTUATORS[task]
        nominal = nominal_bound(noisy, argument)
        rows = []
        for fraction in fractions:
            start = time.perf_counter()
            r = ladders.references(noisy, episodes=episodes, **{argument: fraction * nominal})
            rows.append(
                {
                    "fraction": fraction,
                    "value": fraction * nominal,
                    "success": float(np.mean(r["reference"]["success"])),
                    "reference_return": float(np.mean(r["reference"]["returns"])),
                    "zero_return": float(np.mean(r["zero"]["returns"])),
                    "wall_s": time.perf_counter() - start,
                }
            )
            print(task, rows[-1], flush=True)
        successes = {row["fraction"]: row["success"] for row in rows}
        out[task] = {
            "id": noisy,
            "argument": argument,
            "nominal": nominal,
            "knee": knee(successes),
            "episodes": episodes,
            "rows": rows,
        }
        save({task: out[task]})
    return out


def save(tasks: dict) -> dict:
    """Merge ``tasks`` into :data:`RECORD` (other tasks' entries kept) and return the record."""
    record = json.loads(RECORD.read_text()) if RECORD.exists() else {"tasks": {}}
    record["tasks"].update(tasks)
    record["tasks"] = {t: record["tasks"][t] for t in mech_envs.LADDERS if t in record["tasks"]}
    record["measured"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    RECORD.write_text(json.dumps(record, indent=1) + "\n")
    return record


def plot(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.0, 4.2), dpi=110)
    for task, entry in record["tasks"].items():
        fractions = [row["fraction"] for row in entry["rows"]]
        success = [100 * row["success"] for row in entry["rows"]]
        ax.plot(fractions, success, marker="o", ms=3.5, label=task)
    ax.axhline(100 * SOLVED, color="0.5", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xticks(FRACTIONS, [f"{f:g}" for f in FRACTIONS])
    ax.set_xlabel("actuator bound / nominal (the -Noisy-v0 rung, test split)")
    ax.set_ylabel("reference success, % of the test episodes")
    ax.set_title("Where the classical law starts to fail")
    ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def table(record: dict) -> str:
    lines = [
        "| task | bound | nominal | " + " | ".join(f"× {f:g}" for f in FRACTIONS) + " | knee |",
        "|---|---|---|" + "---|" * len(FRACTIONS) + "---|",
    ]
    for task, entry in record["tasks"].items():
        measured = {row["fraction"]: row["success"] for row in entry["rows"]}
        cells = " | ".join(
            f"{100 * measured[f]:.0f} %" if f in measured else "–" for f in FRACTIONS
        )
        knee_cell = "none" if entry["knee"] is None else f"× {entry['knee']:g}"
        lines.append(
            f"| {task} | `{entry['argument']}` | {entry['nominal']:.4g} | {cells} | {knee_cell} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="*", default=list(mech_envs.LADDERS))
    parser.add_argument("--episodes", type=int, default=ladders.EPISODES)
    parser.add_argument(
        "--fractions", type=float, nargs="*", default=list(FRACTIONS), help="of the nominal bound"
    )
    parser.add_argument("--plot", action="store_true", help="only draw the figure and table again")
    args = parser.parse_args()
    if not args.plot:
        sweep(args.tasks, args.episodes, sorted(args.fractions, reverse=True))
    record = save({})
    plot(record, FIGURE)
    print(table(record))


if __name__ == "__main__":
    main()
