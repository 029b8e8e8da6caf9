"""The main job: the intermediate-axis theorem, uncontrolled and held by the classical controller.

    make demo            # = python -m training.demo --out runs/demo

Rolls out IntermediateAxis-v0 from one seed twice — zero torque, and the saturated PD law — and
writes to ``--out``: ``spin.png`` (w(t) and the spin angle of both runs), ``tumble.gif`` (the two
bodies side by side) and ``summary.json`` (returns, episode lengths, worst spin angle).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import gymnasium as gym
import numpy as np

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs.controllers import classical_controller

ENV_ID = "mech_envs/IntermediateAxis-v0"


def rollout(policy: str, seed: int, frames: bool, **env_kwargs) -> dict:
    """One episode; ``policy`` is "zero" or "classical". Records t, w, spin angle, reward, frames."""
    env = gym.make(ENV_ID, render_mode="rgb_array" if frames else None, **env_kwargs)
    controller = classical_controller(env)
    obs, info = env.reset(seed=seed)
    record = {"t": [0.0], "w": [env.unwrapped.state[4:]], "angle": [info["spin_angle"]], "frames": [env.render()] if frames else []}
    total, steps, done = 0.0, 0, False
    while not done:
        action = np.zeros(3, dtype=np.float32) if policy == "zero" else controller.predict(obs)[0]
        obs, reward, terminated, truncated, info = env.step(action)
        total, steps, done = total + reward, steps + 1, terminated or truncated
        record["t"].append(steps * env.unwrapped.dt)
        record["w"].append(env.unwrapped.state[4:])
        record["angle"].append(info["spin_angle"])
        if frames and steps % 2 == 0:
            record["frames"].append(env.render())
    record.update(episode_return=total, length=steps, terminated=terminated, success=bool(info["is_success"]))
    return record


def plot(runs: dict, path: pathlib.Path, max_angle: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, (name, run) in zip(axes[:2], runs.items()):
        w = np.array(run["w"])
        for i, color in enumerate(("tab:red", "tab:green", "tab:blue")):
            ax.plot(run["t"], w[:, i], color=color, label=f"$w_{i + 1}$")
        ax.set_ylabel("rad/s")
        ax.set_title(name)
        ax.legend(loc="lower left", ncol=3)
        ax.grid(alpha=0.3)
    for name, run in runs.items():
        axes[2].plot(run["t"], np.degrees(run["angle"]), label=name)
    axes[2].axhline(np.degrees(max_angle), color="k", ls="--", lw=1, label="termination angle")
    axes[2].set_ylabel("angle of w from axis 2 (deg)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend()
    axes[2].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_gif(runs: dict, path: pathlib.Path, fps: int = 15) -> None:
    from PIL import Image, ImageDraw

    names = list(runs)
    n = max(len(runs[k]["frames"]) for k in names)
    images = []
    for i in range(n):
        # a run that ended early keeps showing its last frame
        tiles = [runs[k]["frames"][min(i, len(runs[k]["frames"]) - 1)] for k in names]
        image = Image.fromarray(np.hstack(tiles))
        draw = ImageDraw.Draw(image)
        for j, name in enumerate(names):
            draw.text((10 + j * tiles[0].shape[1], 10), name, fill=(20, 20, 20))
        draw.text((10, tiles[0].shape[0] - 20), f"t = {2 * i * 0.1:4.1f} s", fill=(20, 20, 20))
        images.append(image.convert("P", palette=Image.ADAPTIVE))
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="runs/demo", type=pathlib.Path)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.time()

    # The task's own episodes (terminating at 20 degrees), for the scores...
    scored = {name: rollout(name, args.seed, frames=False) for name in ("zero", "classical")}
    # ...and, for the pictures, the same seed with termination switched off so the tumble shows in full.
    shown = {
        "uncontrolled (zero torque)": rollout("zero", args.seed, frames=True, max_angle=np.pi),
        "saturated PD law": rollout("classical", args.seed, frames=True),
    }
    plot(shown, args.out / "spin.png", max_angle=gym.make(ENV_ID).unwrapped.max_angle)
    write_gif(shown, args.out / "tumble.gif")

    summary = {
        "env": ENV_ID,
        "seed": args.seed,
        **{f"{k}_{m}": scored[k][m] for k in scored for m in ("episode_return", "length", "success")},
        "worst_angle_deg_uncontrolled_30s": float(np.degrees(max(shown["uncontrolled (zero torque)"]["angle"]))),
        "worst_angle_deg_classical": float(np.degrees(max(shown["saturated PD law"]["angle"]))),
        "wall_s": round(time.time() - start, 1),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"IntermediateAxis-v0, seed {args.seed}: the spin about the intermediate axis of I = (1/2, 1/3, 1/4)")
    print(f"  uncontrolled : return {summary['zero_episode_return']:7.1f}  (tumbled past 20 deg after {summary['zero_length']} of 300 steps)")
    print(f"  saturated PD : return {summary['classical_episode_return']:7.1f}  (worst angle {summary['worst_angle_deg_classical']:.2f} deg, held all 300 steps)"
          if summary["classical_success"] else f"  saturated PD : return {summary['classical_episode_return']:7.1f}")
    print(f"wrote {args.out}/spin.png, {args.out}/tumble.gif, {args.out}/summary.json in {summary['wall_s']} s")


if __name__ == "__main__":
    main()
