"""The generated part of the documentation site, written by ``docs/conf.py`` at every build.

Everything here is derived from the package itself, so the site cannot drift from the code:

- one page per registered id (``docs/envs/<Name>.md``) from the env class's own docstring, with an
  animation of the classical controller (and of the uncontrolled system where that is the point)
  and a plot of the task's key quantity over an episode, both made by running the env;
- the API reference (``docs/api.md``): the modules a user calls, in sections, and the envs'
  modules; every other module on ``docs/internals.md``;
- the verification list (``docs/_generated/tests.md``): each physics test module's docstring and
  its tests' docstrings, read from the test files;
- the variation page's generated parts (``docs/_generated/presets.md``, ``challenge-ranges.md``,
  ``challenge-returns.md``, included by ``docs/variation.md``): the challenge presets' knobs from
  :data:`mech_envs.challenges.PRESETS`, every task's ``challenge_ranges``, and the classical
  controllers' returns under each preset (``benchmarks/challenge_returns.py``, its plot and table);
  each env page's "Variation and challenges" section is its task's ``challenge_ranges``;
- the ladders page's generated part (``docs/_generated/ladders.md``, included by
  ``docs/ladders.md``): the rungs of :data:`mech_envs.RUNGS`, every task's ladder and held-out box,
  and the protocol's figure (``docs/_static/protocol.png``, written by ``training.protocol``).

The animations and plots are cached in ``docs/_figures/``: they are made again only when a file of
the package (or this script; for the challenge returns, also their benchmark script) changed, so a
rebuild with nothing changed runs no env.  Run it alone
with ``python docs/generate.py`` (``--force`` remakes the figures).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import hashlib
import importlib
import inspect
import json
import pkgutil
import re
import sys
import time
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
FIGURES = DOCS / "_figures"
ENV_PAGES = DOCS / "envs"
GENERATED = DOCS / "_generated"
#: the benchmark whose plot and table the variation page shows (run in-process when stale)
CHALLENGE_SCRIPT = ROOT / "benchmarks" / "challenge_returns.py"
CHALLENGE_PLOT = "challenge-returns.png"

#: the test modules whose references the physics page lists
PHYSICS_TESTS = (
    "test_rigid_body.py",
    "test_lagrangian.py",
    "test_hamiltonian.py",
    "test_sliding_wedge.py",
    "test_spherical_pendulum.py",
    "test_spherical_pendulum_swing_up.py",
    "test_dzhanibekov_flip.py",
    "test_reorientation.py",
    "test_sleeping_top.py",
    "test_gravitation.py",
    "test_kepler_rendezvous.py",
    "test_lyapunov_orbit.py",
    "test_lagrange_triangle.py",
    "test_user_systems.py",
    "test_task.py",
    "test_golden.py",
)

#: an animation's frame budget: an episode is shown every k-th step (k = steps / 60, rounded up),
#: each frame for k·dt / playback_speed seconds, the rate RecordVideo plays the env's frames at
MAX_FRAMES = 60


@dataclasses.dataclass(frozen=True)
class Figure:
    """What an env page shows: the quantity plotted (an ``info`` key, its label and unit factor),
    the lines drawn across the plot (``(label, attribute of the env or DERIVED, factor)``), the
    episode's seed, a log scale, and whether the uncontrolled system is shown too."""

    key: str
    label: str
    factor: float = 1.0
    limits: tuple[tuple[str, str, float], ...] = ()  # (label, env attribute, factor)
    uncontrolled: bool = False
    seed: int = 0
    log: bool = False
    past_the_end: bool = False  # the uncontrolled run goes on after its termination


DEG = float(np.degrees(1.0))
FIGURES_OF = {
    "mech_envs/IntermediateAxis-v0": Figure(
        "spin_angle",
        "spin angle θ (°)",
        DEG,
        (("fails above", "max_angle", DEG), ("success below", "success_angle", DEG)),
        uncontrolled=True,
        past_the_end=True,  # the tumble: the spin flips
    ),
    "mech_envs/DzhanibekovFlip-v0": Figure(
        "flip_angle",
        "flip angle θ₋, w to body axis -2 (°)",
        DEG,
        (("success below", "success_angle", DEG),),
        uncontrolled=True,  # the free flip and the flip back: the orbit the task catches
    ),
    "mech_envs/Reorientation-v0": Figure(
        "attitude_error",
        "attitude error φ (°)",
        DEG,
        (("success below", "success_angle", DEG),),
        log=True,
    ),
    "mech_envs/NutationDamping-v0": Figure(
        "transverse_rate",
        "transverse rate |w1, w2| (rad/s)",
        limits=(("success below", "success_threshold", 1.0),),
        uncontrolled=True,
        log=True,
    ),
    "mech_envs/HeavyTop-v0": Figure(
        "inclination",
        "inclination θ (°)",
        DEG,
        (("target", "target_inclination", DEG), ("falls at", "fall_inclination", DEG)),
        uncontrolled=True,
    ),
    "mech_envs/SleepingTop-v0": Figure(
        "inclination",
        "inclination θ (°)",
        DEG,
        (("success below", "success_angle", DEG), ("falls at", "fall_inclination", DEG)),
        uncontrolled=True,  # it precesses at its tilt, then falls once the spin is below critical
    ),
    "mech_envs/SlidingWedge-v0": Figure(
        "position_error", "ball's distance from the target q - q* (m)", uncontrolled=True
    ),
    "mech_envs/SphericalPendulum-v0": Figure(
        "tilt",
        "tilt from upright ψ (°)",
        DEG,
        (("success below", "success_tilt", DEG),),
        uncontrolled=True,
    ),
    "mech_envs/SphericalPendulumSwingUp-v0": Figure(
        "tilt",
        "tilt from upright ψ (°)",
        DEG,
        (("success below", "success_tilt", DEG),),
    ),
    "mech_envs/KeplerTransfer-v0": Figure(
        "a", "semi-major axis a (AU)", limits=(("target", "target_a", 1.0),)
    ),
    "mech_envs/KeplerRendezvous-v0": Figure(
        "position_error",
        "distance to Mars at arrival |r - r*| / |r*|",
        limits=(("success below", "tolerance", 1.0),),
        uncontrolled=True,  # the coast: the Earth's orbit, far from Mars at arrival
        log=True,
    ),
    "mech_envs/ThreeBodyStationKeeping-v0": Figure(
        "distance_from_l1",
        "distance from L1 (Earth-Moon = 1)",
        limits=(("fails above", "radius", 1.0),),
        uncontrolled=True,
        log=True,
        past_the_end=True,  # the drift away from L1
    ),
    "mech_envs/ThreeBodyTransfer-v0": Figure(
        "distance_from_moon",
        "distance from the Moon (Earth-Moon = 1)",
        limits=(("capture within", "capture_radius", 1.0),),
    ),
    "mech_envs/LyapunovOrbit-v0": Figure(
        "distance_to_orbit",
        "distance to orbit (EM = 1)",
        limits=(("success within", "tolerance", 1.0), ("fails above", "max_distance", 1.0)),
        uncontrolled=True,
        log=True,
        past_the_end=True,  # the drift off the orbit
    ),
    "mech_envs/LagrangeTriangle-v0": Figure(
        "error",
        "largest relative error (sides, rate)",
        limits=(("success below", "tolerance", 1.0), ("breaks above", "breakup", 1.0)),
        uncontrolled=True,  # the break-up, one to two orbits in
        log=True,
    ),
}

#: thresholds the plots draw that are not attributes of an env under the same name
DERIVED = {
    "success_threshold": lambda e: e.success_rate * e.spin_rate,
    "success_tilt": lambda e: 0.1,
}


def page_name(env_id: str) -> str:
    return env_id.split("/", 1)[1]


def write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` unless the file already holds it (Sphinx then need not read it again)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


# ----- the figures ---------------------------------------------------------------------------------
def source_key(*extra: Path) -> str:
    """A hash of everything a figure depends on: the package's files (its code and its data, the
    font) and this script (and the files ``extra``)."""
    digest = hashlib.sha256()
    package = [p for p in (ROOT / "mech_envs").rglob("*") if p.suffix in (".py", ".txt")]
    for path in sorted(package) + [Path(__file__), *extra]:
        digest.update(str(path.relative_to(ROOT)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def run_episode(env_id: str, figure: Figure, controlled: bool) -> dict:
    """One episode of ``env_id`` (classical controller, or zero action): frames (a subsample) and
    the info entry ``figure.key`` at every step.  With ``figure.past_the_end`` the uncontrolled run
    goes on past a termination to the episode's length, so that the picture shows what the task
    prevents."""
    seed, key = figure.seed, figure.key
    import gymnasium as gym

    import mech_envs  # noqa: F401  (registers the ids)
    from mech_envs.controllers import classical_controller

    env = gym.make(env_id, render_mode="rgb_array")
    steps = env.spec.max_episode_steps
    stride = max(1, int(np.ceil(steps / MAX_FRAMES)))
    obs, info = env.reset(seed=seed)
    task = env.unwrapped
    controller = classical_controller(env) if controlled else None
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    times, values, frames, ended = [0.0], [float(info[key])], [env.render()], None
    for step in range(1, steps + 1):
        action = controller.predict(obs, deterministic=True)[0] if controller else zero
        # the raw env past a termination (Gymnasium's wrappers refuse a step after one)
        obs, _, terminated, _, info = (task if ended else env).step(action)
        times.append(step * task.dt)
        values.append(float(info[key]))
        if step % stride == 0 or step == steps:
            frames.append(task.render())
        if terminated and ended is None:
            ended = step * task.dt
            if controlled or not figure.past_the_end or info.get("numerical_error"):
                frames.append(task.render())
                break
    return {
        "times": np.array(times),
        "values": np.array(values),
        "frames": frames,
        "frame_seconds": stride * task.dt / task.playback_speed,
        "ended": ended,
        "success": bool(info.get("is_success", False)),
        "env": task,
        "controller": f"{type(controller).__module__}.{type(controller).__qualname__}"
        if controller
        else None,
    }


def save_animation(frames: list[np.ndarray], seconds: float, path: Path) -> None:
    """An animated WebP, each frame shown ``seconds`` (the env's playback rate), looping."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    duration = max(int(round(1000 * seconds)), 20)
    durations = [duration] * (len(images) - 1) + [1500]  # a pause on the last frame
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=durations,
        loop=0,
        quality=70,
        method=4,
    )


def save_plot(env_id: str, figure: Figure, runs: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4), dpi=100)
    colors = {"classical controller": "tab:blue", "no control": "tab:red"}
    for name, run in runs.items():
        ax.plot(run["times"], figure.factor * run["values"], color=colors[name], label=name)
        if run["ended"] is not None and name == "no control":
            ax.axvline(run["ended"], color="tab:red", lw=0.8, ls=":")
    env = next(iter(runs.values()))["env"]
    for (label, attribute, factor), style in zip(figure.limits, ("--", "-.", ":")):
        # the env's own attribute first: a task may have what another task's plot derives
        value = getattr(env, attribute) if hasattr(env, attribute) else DERIVED[attribute](env)
        ax.axhline(factor * float(value), color="0.35", lw=1, ls=style, label=label)
    if figure.log:
        ax.set_yscale("log")
    ax.set_xlabel(f"time ({env.time_unit})")
    ax.set_ylabel(figure.label)
    ax.set_title(f"{page_name(env_id)}: one episode, seed {figure.seed}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def make_figures(force: bool = False) -> dict:
    """Every env's animations and plot in :data:`FIGURES`, remade only when :func:`source_key`
    changed; returns the record of what each page shows (also kept in ``figures.json``)."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    record_path = FIGURES / "figures.json"
    key = source_key()
    if record_path.exists() and not force:
        record = json.loads(record_path.read_text())
        if record.get("key") == key and all(
            (FIGURES / name).exists()
            for entry in record["envs"].values()
            for name in entry["files"]
        ):
            return record
    record = {"key": key, "envs": {}}
    for env_id, figure in FIGURES_OF.items():
        started = time.perf_counter()
        name = page_name(env_id)
        runs = {"classical controller": run_episode(env_id, figure, True)}
        if figure.uncontrolled:
            runs["no control"] = run_episode(env_id, figure, False)
        entry = {
            "files": [],
            "success": {},
            "ended": {},
            "controller": runs["classical controller"]["controller"],
        }
        for label, run in runs.items():
            suffix = "classical" if label == "classical controller" else "uncontrolled"
            file = f"{name}-{suffix}.webp"
            save_animation(run["frames"], run["frame_seconds"], FIGURES / file)
            entry["files"].append(file)
            entry["success"][label] = run["success"]
            entry["ended"][label] = run["ended"]
        plot = f"{name}-plot.png"
        save_plot(env_id, figure, runs, FIGURES / plot)
        entry["files"].append(plot)
        entry["seconds"] = round(time.perf_counter() - started, 2)
        record["envs"][env_id] = entry
        print(f"docs/generate.py: {env_id} figures in {entry['seconds']} s", file=sys.stderr)
    record_path.write_text(json.dumps(record, indent=1))
    return record


# ----- variation and challenges ----------------------------------------------------------------
def challenge_script():
    """``benchmarks/challenge_returns.py`` as a module (``benchmarks/`` is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("challenge_returns", CHALLENGE_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_challenge_figure(force: bool = False) -> dict:
    """The classical controllers' returns under each preset (:data:`CHALLENGE_PLOT` and the
    episodes' results in ``challenge-returns.json``), remade only when :func:`source_key` of the
    package, this script and the benchmark changed; returns the results."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    record_path = FIGURES / "challenge-returns.json"
    key = source_key(CHALLENGE_SCRIPT)
    if record_path.exists() and (FIGURES / CHALLENGE_PLOT).exists() and not force:
        record = json.loads(record_path.read_text())
        if record.get("key") == key:
            return record["results"]
    script = challenge_script()
    results = script.measure(log=lambda line: print(f"docs/generate.py: {line}", file=sys.stderr))
    results["measured"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    script.plot(results, FIGURES / CHALLENGE_PLOT)
    record_path.write_text(json.dumps({"key": key, "results": results}, indent=1))
    print(f"docs/generate.py: challenge returns in {results['seconds']} s", file=sys.stderr)
    return results


def challenge_returns_page(results: dict) -> str:
    """The variation page's plot and table (``_generated/challenge-returns.md``; the paths are the
    including page's, ``docs/variation.md``)."""
    table = challenge_script().table(results)
    n, seed = results["episodes"], results["seed"]
    tasks = ", ".join(f"`{env_id}`" for env_id in results["tasks"])
    return "\n".join(
        [
            f"```{{figure}} _figures/{CHALLENGE_PLOT}",
            ":alt: episode returns of the classical controllers under each challenge preset",
            ":width: 100%",
            "",
            f"The classical controller's return in each of {n} seeded episodes (seeds {seed}–"
            f"{seed + n - 1}) of {tasks} under each preset: a box of the returns, a dot for each "
            "episode that ends a success and a cross for one that does not; the success rate "
            "under each preset's name.",
            "```",
            "",
            table,
            "",
            f"Made by `python benchmarks/challenge_returns.py` ({results['seconds']} s, "
            f"{results.get('measured', 'at the last build')}); `docs/generate.py` runs it again "
            "when the package changes.",
            "",
        ]
    )


def _challenge_meanings() -> dict[str, str]:
    """Each knob's meaning, from the table in :mod:`mech_envs.challenges`' docstring (the knobs the
    table names only inside another's row are "with" that knob)."""
    from mech_envs import challenges

    rows: dict[str, str] = {}
    lines = (challenges.__doc__ or "").splitlines()
    rules = [k for k, line in enumerate(lines) if line.startswith("====")]
    if len(rules) >= 3:
        column = lines[rules[0] + 1].find("what it does")
        name = None
        for line in lines[rules[1] + 1 : rules[2]]:
            if line.startswith("``"):
                name = line[2 : line.index("``", 2)]
                rows[name] = line[column:].strip()
            elif name and line.strip():
                rows[name] += " " + line.strip()
    for knob in (f.name for f in dataclasses.fields(challenges.Challenge)):
        if knob not in rows:
            owner = next((k for k, text in rows.items() if f"``{knob}``" in text), None)
            rows[knob] = f"with ``{owner}`` (its row)" if owner else ""
    return rows


def _knob_value(challenge, knob: str) -> str:
    value = getattr(challenge, knob)
    if knob == "failure_steps" and not challenge.actuator_failure:
        return "–"
    if knob == "disturbance_steps" and not challenge.disturbance:
        return "–"
    if isinstance(value, tuple):
        return f"{value[0]}–{value[1]}"
    return "0" if not value else f"{value:g}"


def presets_page() -> str:
    """The presets' knobs (``_generated/presets.md``): a row per knob of
    :class:`mech_envs.challenges.Challenge`, a column per preset of :data:`~mech_envs.challenges.PRESETS`."""
    from mech_envs import challenges

    names = list(challenges.PRESETS)
    meanings = _challenge_meanings()
    lines = [
        "| knob | " + " | ".join(f"`{n}`" for n in names) + " | what it does, each step and row |",
        "|---|" + "---|" * len(names) + "---|",
    ]
    for field in dataclasses.fields(challenges.Challenge):
        cells = [_knob_value(challenges.PRESETS[n], field.name) for n in names]
        meaning = _CODE.sub(lambda m: m.group(0).replace("|", r"\|"), meanings[field.name])
        lines.append(f"| `{field.name}` | " + " | ".join(cells) + f" | {meaning} |")
    return "\n".join(lines) + "\n"


def _number(value) -> str:
    return f"{float(value):.4g}"


def _range(low, high, nominal) -> str:
    """``low – high`` (vectors component-wise), with ``±f %`` where it is symmetric about the
    nominal value by one fraction."""
    low, high = np.atleast_1d(low).astype(float), np.atleast_1d(high).astype(float)
    shown = (
        (lambda v: _number(v[0]))
        if low.size == 1
        else (lambda v: "(" + ", ".join(_number(x) for x in v) + ")")
    )
    text = f"{shown(low)} – {shown(high)}"
    try:
        nominal = np.broadcast_to(np.asarray(nominal, dtype=float), low.shape)
    except (TypeError, ValueError):
        return text
    if np.all(nominal > 0):
        fractions = np.concatenate([(high - nominal) / nominal, (nominal - low) / nominal])
        if np.ptp(fractions) < 1e-9 and fractions[0] > 0:
            text += f" (±{100 * fractions[0]:.3g} %)"
    return text


def _compact(values) -> str:
    """Numbers shown once where they are all equal, else as a tuple."""
    values = np.ravel(values)
    if values.size and np.all(values == values[0]):
        return _number(values[0])
    return "(" + ", ".join(_number(v) for v in values) + ")"


def preset_rows(env_id: str) -> list[tuple[str, str, list[str]]]:
    """A task's presets as rows ``(what, default, a cell per preset but "none")``: a row per argument its
    ``challenge_ranges`` draw (its meaning from the Arguments declaration, its default, the range),
    then what the shared knobs mean for this task: the observation noise's σ per entry (the knob
    times the entry's observation-space bound, :class:`mech_envs.challenges.Channel`'s scale) and
    the arguments that ``parameter_drift`` walks (the randomised scalars the record holds as
    themselves)."""
    import gymnasium as gym

    from mech_envs import challenges

    presets = [p for p in challenges.PRESET_NAMES if p != "none"]
    envs = {p: gym.make(env_id, challenge=p).unwrapped for p in presets}
    cls = type(envs[presets[0]])
    ranges = cls.challenge_ranges
    arguments = {a.name: a for a in cls.arguments}
    names = list(dict.fromkeys(n for p in presets for n in ranges.get(p, {})))
    escape = lambda text: _CODE.sub(lambda m: m.group(0).replace("|", r"\|"), text)  # noqa: E731
    rows = []
    for name in names:
        argument = arguments.get(name)
        default = argument.default if argument is not None else None
        shown = argument.shown if argument is not None and argument.shown else _compact(default)
        meaning = f": {escape(argument.meaning)}" if argument is not None else ""
        cells = [
            _range(*ranges[p][name], default) if name in ranges.get(p, {}) else "nominal"
            for p in presets
        ]
        rows.append((f"`{name}`{meaning}", shown, cells))
    sigma = []
    for p in presets:
        task = envs[p]
        scale = challenges.Channel(
            challenges.PRESETS[p], 1, task.action_dim, task.observation_space
        ).scale
        sigma.append(_compact(challenges.PRESETS[p].observation_noise * scale))
    rows.append(
        (
            "observation noise σ per entry, in the observation's units (`observation_noise` × "
            "the entry's observation-space bound)",
            "0",
            sigma,
        )
    )
    drifting = []
    for p in presets:
        task = envs[p]
        if not challenges.PRESETS[p].parameter_drift:
            drifting.append("–")
            continue
        slots = set(task.new_channel(1).drift_slots.tolist())
        record = task.layout.record
        walked = [f"`{f}`" for f in record._fields if getattr(record, f) in slots]
        drifting.append(", ".join(walked) or "none")
    rows.append(
        (
            "arguments `parameter_drift` walks (randomised scalars held in the record as themselves)",
            "–",
            drifting,
        )
    )
    for task in envs.values():
        task.close()
    return rows


def challenge_ranges_table(env_id: str) -> list[str]:
    """An env page's table of its presets (:func:`preset_rows`), a column per preset."""
    from mech_envs.challenges import PRESET_NAMES

    presets = PRESET_NAMES[1:]
    lines = [
        "| | default | " + " | ".join(f"`{p}`" for p in presets) + " |",
        "|---|---|" + "---|" * len(presets),
    ]
    for what, default, cells in preset_rows(env_id):
        lines.append(f"| {what} | {default} | " + " | ".join(cells) + " |")
    return lines


def challenge_section(env_id: str, cls) -> list[str]:
    """An env page's "Variation and challenges" section: the task's randomised physics per preset
    and where the knobs every task shares are described."""
    return [
        "## Variation and challenges",
        "",
        f'`gym.make("{env_id}", challenge="easy" | "medium" | "hard")` (also `gym.make_vec`,',
        "`make_sb3_vec_env`) draws the arguments below uniformly in their ranges at every reset",
        '(the episode\'s values are `info["parameters"]`; a `randomize=` given beside a challenge',
        "replaces them by name), on top of the noise, delays, failures and pushes every task shares:",
        "the knobs and their values per preset are on",
        "[Variation and challenges](../variation.md#the-presets), with the classical controllers'",
        'returns under each. `challenge="none"`, the default, is the v0 task bit for bit.',
        "",
        *challenge_ranges_table(env_id),
        "",
        f"The ranges are `{cls.__name__}.challenge_ranges`; an argument they do not name keeps its"
        " value.",
        "",
    ]


def challenge_ranges_page() -> str:
    """Every task's randomised physics per preset, one table (``_generated/challenge-ranges.md``):
    the arguments' rows of :func:`preset_rows`, and the observation noise's σ."""
    from mech_envs.challenges import PRESET_NAMES

    presets = PRESET_NAMES[1:]
    lines = [
        "| task | argument | default | " + " | ".join(f"`{p}`" for p in presets) + " |",
        "|---|---|---|" + "---|" * len(presets),
    ]
    for env_id in FIGURES_OF:
        name = page_name(env_id)
        rows = preset_rows(env_id)
        for k, (what, default, cells) in enumerate(rows[:-2]):
            task = f"[{name}](envs/{name}.md)" if k == 0 else ""
            what = what.split(":", 1)[0]  # the name alone: the meanings are on the env pages
            lines.append(f"| {task} | {what} | {default} | " + " | ".join(cells) + " |")
        what, default, cells = rows[-2]
        lines.append("| | observation noise σ | 0 | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ----- docstrings as MyST Markdown ---------------------------------------------------------------
_ROLE = re.compile(r":(class|mod|func|meth|attr|data|obj|exc):`~?([^`]+)`")
_CODE = re.compile(r"``.+?``|`[^`]+`")


def docstring_to_myst(doc: str) -> str:
    """An env docstring (Markdown headings and tables, reST roles, ``>>>`` examples) as MyST: the
    roles in MyST's spelling and each doctest block fenced as a Python console."""
    lines = inspect.cleandoc(doc).splitlines()
    out: list[str] = []
    in_doctest = False
    for line in lines:
        if line.startswith(">>>") and not in_doctest:
            out += ["", "```pycon"]
            in_doctest = True
        elif in_doctest and not line.strip():
            out.append("```")
            in_doctest = False
        if not in_doctest and line.lstrip().startswith("|"):
            line = _CODE.sub(lambda m: m.group(0).replace("|", r"\|"), line)  # a pipe in a cell
        out.append(line if in_doctest else _ROLE.sub(r"{py:\1}`\2`", line))
    if in_doctest:
        out.append("```")
    return "\n".join(out)


def with_section(body: str, section: list[str], before: str = "## Version History") -> list[str]:
    """``body``'s lines with ``section`` inserted above its heading ``before`` (at the end where it
    has none)."""
    lines = body.splitlines()
    at = next((k for k, line in enumerate(lines) if line.strip() == before), len(lines))
    return [*lines[:at], *section, *lines[at:]]


def controller_section(body: str, controller, qualified: str) -> list[str]:
    """The page's "Classical Controller" section (above its Version History), where the class's
    docstring has none: the controller's first paragraph and its class."""
    if "## Classical Controller" in body:
        return []
    first = inspect.cleandoc(controller.__doc__ or "").split("\n\n")[0].replace("\n", " ")
    return ["## Classical Controller", "", f"{first} ({{py:class}}`{qualified}`)", ""]


def ladder_section(env_id: str) -> list[str]:
    """The page's "Ladder" section: the task's rungs (mech_envs.LADDERS) and the split."""
    import mech_envs

    ladder = next(ladder for ladder in mech_envs.LADDERS.values() if ladder[0] == env_id)
    lines = ["## Ladder", "", "The task's rungs, easy to hard ([Ladders](../ladders.md)):", ""]
    lines += [f"- `{rung}`" for rung in ladder]
    lines += [
        "",
        'Every rung takes `split="test"`: the physics of its held-out box, outside the training ranges.',
        "",
    ]
    return lines


def env_page(env_id: str, record: dict) -> str:
    import gymnasium as gym

    spec = gym.spec(env_id)
    env = gym.make(env_id)
    task = env.unwrapped
    cls = type(task)
    entry = record["envs"][env_id]
    # the controller the figures ran (recorded then: building one may plan a whole transfer)
    module, _, qualname = entry["controller"].rpartition(".")
    controller = getattr(importlib.import_module(module), qualname)
    doc = inspect.cleandoc(cls.__doc__)
    summary, _, body = doc.partition("\n")
    name = page_name(env_id)
    figure = FIGURES_OF[env_id]
    cells = []
    for file, (label, success) in zip(entry["files"], entry["success"].items()):
        ended = entry["ended"][label]
        outcome = "a success" if success else ("ends early" if ended is not None else "no success")
        if label == "no control" and ended is not None:
            outcome = f"the episode ends at t = {ended:.4g} {task.time_unit}" + (
                "; shown on to its full length" if figure.past_the_end else ""
            )
        cells.append(
            f"  - ![{name}, {label}](../_figures/{file})\n\n"
            f"    {label.capitalize()} (seed {figure.seed}): {outcome}."
        )
    wide = "ThreeBody" in name  # two panels: one animation a row
    rows = [[c] for c in cells] if wide else [cells]
    shown = [
        "```{list-table}",
        f":class: animations{' wide' if wide else ''}",
        "",
        *("\n".join(["* " + row[0][2:], *row[1:]]) for row in rows),
        "```",
        "",
    ]
    fps = task.metadata["render_fps"]
    lines = [
        f"# {name}",
        "",
        f"**`{env_id}`** — {summary.strip()}",
        "",
        *shown,
        f"```{{figure}} ../_figures/{name}-plot.png",
        f":alt: {name}: {figure.label} over an episode",
        ":width: 100%",
        "",
        f"{figure.label} over one episode (seed {figure.seed}) under the classical controller"
        + (" and with no control." if figure.uncontrolled else "."),
        "```",
        "",
        "| | |",
        "|---|---|",
        f"| id | `{env_id}` |",
        f"| class | {{py:class}}`{cls.__module__}.{cls.__qualname__}` |",
        f"| episode | {spec.max_episode_steps} steps of dt = {task.dt:g} {task.time_unit} |",
        f"| action space | `{task.action_space}` |",
        f"| observation space | `{task.observation_space}` |",
        f"| classical controller | {{py:class}}`{entry['controller']}` |",
        f"| frames | `render_fps` = playback_speed / dt = {task.playback_speed:g} / {task.dt:g} = "
        f"{fps:g} (RecordVideo plays {task.playback_speed:g} {task.time_unit} per second) |",
        "",
        *with_section(
            docstring_to_myst(body),
            [
                *controller_section(body, controller, entry["controller"]),
                *ladder_section(env_id),
                *challenge_section(env_id, cls),
            ],
        ),
        "",
    ]
    env.close()
    return _ROLE.sub(r"{py:\1}`\2`", "\n".join(lines))


# ----- API reference and the tests' list ------------------------------------------------------------
def modules() -> list[str]:
    import mech_envs

    names = ["mech_envs"]
    names += [m.name for m in pkgutil.walk_packages(mech_envs.__path__, "mech_envs.")]
    return sorted(names)


#: the API reference's sections, in a user's order: what one makes and runs first; every module
#: not named here (the task layer, the drivers, the systems' kernels) is on the internals page
API_SECTIONS = (
    (
        "Making environments",
        "Importing the package registers every id; the ladders name each task's rungs and the "
        "held-out split; randomisation and the challenge presets vary any env's physics.",
        ("mech_envs", "mech_envs.ladders", "mech_envs.variation", "mech_envs.challenges"),
    ),
    (
        "Batches and Stable-Baselines3",
        "The native vector env (``gym.make_vec``) and its SB3 ``VecEnv``.",
        ("mech_envs.vector", "mech_envs.sb3"),
    ),
    (
        "A fresh machine",
        "The kernels of many ids compiled ahead, one process per core (a CI runner, a Ray node).",
        ("mech_envs.warm",),
    ),
    (
        "Wrappers",
        "Histories of observations (and actions), for a single env, a vector env and an SB3 ``VecEnv``.",
        ("mech_envs.wrappers",),
    ),
    (
        "Controllers and references",
        "Each task's classical controller and the stronger references the benchmark scores by.",
        ("mech_envs.controllers",),
    ),
    (
        "Your own system",
        "T and V (or H), forces and a task: an env as fast and complete as the built-in ones.",
        ("mech_envs.lagrangian", "mech_envs.envs.lagrangian_env", "mech_envs.render.canvas"),
    ),
)


def env_modules() -> list[str]:
    """The modules of the registered envs' classes, in the registry's order."""
    import gymnasium as gym

    from mech_envs.registration import ENV_IDS

    names = [gym.spec(env_id).entry_point.partition(":")[0] for env_id in ENV_IDS]
    return list(dict.fromkeys(names))


def automodule(name: str) -> list[str]:
    return [f"### `{name}`", "", "```{eval-rst}", f".. automodule:: {name}", "```", ""]


def api_page() -> str:
    lines = [
        "# API reference",
        "",
        "What a user of the package calls, in the order one meets it. The task layer, the drivers",
        "and the systems' equations are on [Internals](internals.md); each env class's whole",
        "documentation is its page under [Environments](envs/index.md).",
        "",
    ]
    for title, text, names in API_SECTIONS:
        lines += [f"## {title}", "", text, ""]
        for name in names:
            lines += automodule(name)
    lines += [
        "## The environments",
        "",
        "One module a task (its page under [Environments](envs/index.md) has the spaces, rewards",
        "and arguments).",
        "",
    ]
    for name in env_modules():
        lines += automodule(name)
    return "\n".join(lines)


def internals_page() -> str:
    listed = {name for _, _, names in API_SECTIONS for name in names} | set(env_modules())
    lines = [
        "# Internals",
        "",
        "The modules under the [API reference](api.md): the task layer (records, formulas, the two",
        "drivers), the systems' equations and kernels, the pictures and the checks. Read",
        "[Architecture](architecture.md) first.",
        "",
    ]
    for name in modules():
        if name not in listed:
            lines += automodule(name)
    return "\n".join(lines).replace("### `", "## `")


def tests_page() -> str:
    lines = []
    for file in PHYSICS_TESTS:
        path = ROOT / "tests" / file
        tree = ast.parse(path.read_text(encoding="utf-8"))
        lines += [f"### `tests/{file}`", "", ast.get_docstring(tree) or "", ""]
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                doc = ast.get_docstring(node)
                lines.append(f"- `{node.name}`" + (f": {' '.join(doc.split())}" if doc else ""))
        lines.append("")
    return "\n".join(lines)


def gallery(record: dict, prefix: str = "") -> str:
    """The animations (one an id), three a row, each a link to its page (``prefix``: the way from the
    including page to the site's root)."""
    cells = []
    for env_id in FIGURES_OF:
        name = page_name(env_id)
        file = record["envs"][env_id]["files"][0]
        page = f"{prefix}envs/{name}.md"
        cells.append(f"[![{name}]({prefix}_figures/{file})]({page})\n\n    [{name}]({page})")
    lines = ["```{list-table}", ":class: gallery", ""]
    for k in range(0, len(cells), 3):
        row = cells[k : k + 3]
        row += ["&nbsp;"] * (3 - len(row))
        lines += ["* - " + row[0], *("  - " + c for c in row[1:])]
    return "\n".join(lines + ["```", ""])


def envs_index(record: dict) -> str:
    """The environments' index page: the registry's ids in its order, each with its summary."""
    import gymnasium as gym

    lines = [
        "# Environments",
        "",
        "One page per registered id, generated from the env class's docstring (`help(env.unwrapped)`",
        "shows the same text), with an animation of the classical controller — and of the",
        "uncontrolled system where the instability is the point — and the task's key quantity over",
        "an episode.",
        "",
        "| id | task |",
        "|---|---|",
    ]
    for env_id in FIGURES_OF:
        module, _, qualname = gym.spec(env_id).entry_point.partition(":")
        cls = getattr(importlib.import_module(module), qualname)
        summary = inspect.cleandoc(cls.__doc__).splitlines()[0]
        lines.append(f"| [`{env_id}`]({page_name(env_id)}.md) | {summary} |")
    lines += ["", "```{toctree}", ":hidden:", "", *(page_name(e) for e in FIGURES_OF), "```", ""]
    return "\n".join(lines)


# ----- the ladders ------------------------------------------------------------------------------
def ladders_page() -> str:
    """The ladders page's generated part (``_generated/ladders.md``; paths are the including page's,
    ``docs/ladders.md``): every task's rungs, its held-out box, and the protocol's figure where a
    run has made it."""
    import gymnasium as gym

    import mech_envs
    from mech_envs.registration import ACTUATORS, RUNGS, WEAK_BOUNDS

    lines = ["| rung | keyword arguments | harder because |", "|---|---|---|"]
    lines.append(
        "| `-v0` | – | the task at its default arguments: one fixed system, seen exactly |"
    )
    for rung, (kwargs, reason) in RUNGS.items():
        shown = ", ".join(f"`{k}={v!r}`" for k, v in kwargs.items())
        if rung == "Weak":
            shown += ", the actuator bound at the knee (the task table)"
        lines.append(f"| `-{rung}-v0` | {shown} | {reason} |")
    lines += [
        "",
        "| task | ladder | test split: held-out box `nominal (1 ± w)` | training ranges of `-Randomized-v0` and `-Noisy-v0` (`-Weak-v0`: scaled to its bound) | `-Weak-v0`'s bound |",
        "|---|---|---|---|---|",
    ]
    for task, ladder in mech_envs.LADDERS.items():
        module, _, qualname = gym.spec(ladder[0]).entry_point.partition(":")
        cls = getattr(importlib.import_module(module), qualname)
        widths = ", ".join(f"`{name}` ± {w:.0%}" for name, w in cls.test_widths.items())
        medium = ", ".join(
            f"`{name}` {low} – {high}"
            for name, (low, high) in cls.challenge_ranges["medium"].items()
        )
        ids = "<br>".join(f"`{env_id}`" for env_id in ladder)
        weak = (
            f"`{ACTUATORS[task]}={WEAK_BOUNDS[task]:.4g}`"
            if task in WEAK_BOUNDS
            else "none (the Noisy rung is the law's limit)"
        )
        lines.append(f"| {task} | {ids} | {widths} | {medium} | {weak} |")
    figure = DOCS / "_static" / "protocol.png"
    if figure.exists():
        lines += [
            "",
            "```{figure} _static/protocol.png",
            ":alt: IQM score against rung, and performance profiles",
            "",
            "The protocol's latest run (RESULTS.md's protocol section has its table, budgets and",
            "seeds): left, the IQM score of each rung level across the tasks with its 95 %",
            "stratified-bootstrap interval; right, the fraction of runs whose score exceeds τ. Where",
            "several algorithms ran, both are drawn on the rungs every one of them ran (the legend",
            "counts the tasks per level), so their curves compare the same tasks.",
            "```",
        ]
    if figure.with_name("protocol_rungs.png").exists():
        lines += [
            "",
            "```{figure} _static/protocol_rungs.png",
            ":alt: every rung's IQM score per task and algorithm",
            "",
            "Every rung each algorithm ran, at its budget: the IQM score on the test split per task",
            "and rung level (grey: not run yet; none: the task has no such rung). The unsaturated",
            "top rungs are the light cells.",
            "```",
        ]
    return "\n".join(lines) + "\n"


def generate(force: bool = False) -> None:
    """Write every generated page (only where its text changed) after the figures."""
    sys.path.insert(0, str(ROOT))
    from mech_envs.registration import ENV_IDS

    if set(FIGURES_OF) != set(ENV_IDS):
        raise RuntimeError(
            f"docs/generate.py: FIGURES_OF names {sorted(FIGURES_OF)}, the registry {sorted(ENV_IDS)}"
        )
    record = make_figures(force)
    for env_id in FIGURES_OF:
        write_if_changed(ENV_PAGES / f"{page_name(env_id)}.md", env_page(env_id, record))
    write_if_changed(DOCS / "api.md", api_page())
    write_if_changed(DOCS / "internals.md", internals_page())
    write_if_changed(GENERATED / "tests.md", tests_page())
    write_if_changed(GENERATED / "gallery.md", gallery(record))
    write_if_changed(ENV_PAGES / "index.md", envs_index(record))
    write_if_changed(GENERATED / "presets.md", presets_page())
    write_if_changed(GENERATED / "challenge-ranges.md", challenge_ranges_page())
    write_if_changed(GENERATED / "ladders.md", ladders_page())
    write_if_changed(
        GENERATED / "challenge-returns.md", challenge_returns_page(make_challenge_figure(force))
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="remake the figures")
    generate(parser.parse_args().force)
