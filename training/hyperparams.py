"""Hyperparameters in rl-zoo3's YAML format (``training/hyperparams/<algo>.yml``, keyed by env id).

The same files serve ``python -m training.train`` and
``python -m rl_zoo3.train --gym-packages mech_envs --conf-file training/hyperparams/ppo.yml``.
rl-zoo3 evaluates ``policy_kwargs`` strings as Python; here they are parsed, never evaluated: only
``dict(key=literal, ...)`` with literal values (and ``activation_fn=nn.Tanh``-style names) is accepted.
"""

from __future__ import annotations

import ast
import importlib
import pathlib
from typing import Any

import numpy as np
import yaml

HYPERPARAMS_DIR = pathlib.Path(__file__).parent / "hyperparams"
#: the SB3 algorithms with an entry file ``hyperparams/<algo>.yml``, in the order tables list them
ALGOS = ("ppo", "sac", "td3")
ZOO_ONLY_KEYS = (
    "n_timesteps",
    "n_envs",
    "policy",
    "normalize",
    "env_wrapper",
    "frame_stack",
    "callback",
    "vec_env_wrapper",
    "normalize_kwargs",
    "noise_type",
    "noise_std",
)


def load(algo: str, env_id: str, path: pathlib.Path | None = None) -> dict[str, Any]:
    """The entry of ``env_id`` in ``<algo>.yml``: its own, else its task's (a ladder's rung above
    the -v0, mech_envs.LADDERS), else ``default``; as written in the file."""
    from mech_envs.ladders import LADDERS, rung_of

    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    table = yaml.safe_load(path.read_text())
    if env_id in table:
        return dict(table[env_id])
    try:
        task = LADDERS[rung_of(env_id)[0]][0]
    except ValueError:  # on no ladder (a user's id)
        task = None
    if task in table:
        return dict(table[task])
    if "default" in table:
        return dict(table["default"])
    raise KeyError(f"{env_id} has no entry in {path} (and there is no 'default')")


def linear_schedule(initial: float):
    """rl-zoo3's ``lin_<value>``: decays linearly from ``initial`` to 0 over training."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _activation(name: str):
    import torch.nn as nn

    attr = name.split(".")[-1]
    if not hasattr(nn, attr):
        raise ValueError(f"unknown activation {name!r}")
    return getattr(nn, attr)


def parse_policy_kwargs(text: str | dict) -> dict[str, Any]:
    """``"dict(net_arch=[64, 64], log_std_init=-1)"`` -> a dict, without evaluating code."""
    if isinstance(text, dict):
        return text
    node = ast.parse(text, mode="eval").body
    if not (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
    ):
        raise ValueError(f"policy_kwargs must look like dict(key=value, ...), got {text!r}")
    out = {}
    for kw in node.keywords:
        if kw.arg == "activation_fn":
            out[kw.arg] = _activation(ast.unparse(kw.value))
        else:
            out[kw.arg] = ast.literal_eval(kw.value)
    return out


def to_model_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The SB3 constructor arguments of a zoo entry (schedules and policy_kwargs resolved)."""
    kwargs = {k: v for k, v in hp.items() if k not in ZOO_ONLY_KEYS}
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = linear_schedule(float(kwargs[key][4:]))
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs["policy_kwargs"])
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs


def action_noise(hp: dict[str, Any], n_actions: int):
    """The exploration noise of an off-policy entry, rl-zoo3's ``noise_type`` ("normal" or
    "ornstein-uhlenbeck") and ``noise_std`` (in the action's units, the same for every component);
    None when the entry has none."""
    kind = hp.get("noise_type")
    if kind is None:
        return None
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    noises = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
    if kind not in noises:
        raise ValueError(f"noise_type must be one of {sorted(noises)}, got {kind!r}")
    std = float(hp.get("noise_std", 0.1))
    if not std > 0:
        raise ValueError(f"noise_std must be > 0, got {std}")
    return noises[kind](mean=np.zeros(n_actions), sigma=std * np.ones(n_actions))


def callbacks(hp: dict[str, Any]) -> list:
    """The SB3 callbacks of an entry's ``callback`` key, in rl-zoo3's forms: a dotted class name, or a
    list of names and ``{name: {keyword: value}}`` mappings (e.g. ``training.adaptive_lr.AdaptiveKL``)."""
    spec = hp.get("callback")
    if spec is None:
        return []
    out = []
    for item in spec if isinstance(spec, list) else [spec]:
        if isinstance(item, str):
            name, kwargs = item, {}
        elif isinstance(item, dict) and len(item) == 1:
            ((name, kwargs),) = item.items()
            kwargs = dict(kwargs or {})
        else:
            raise ValueError(f"callback: a dotted class name or {{name: {{kwargs}}}}, got {item!r}")
        module, _, attr = name.rpartition(".")
        if not module:
            raise ValueError(f"callback: {name!r} is not a dotted module.Class name")
        out.append(getattr(importlib.import_module(module), attr)(**kwargs))
    return out


def normalize_kwargs(hp: dict[str, Any]) -> dict[str, Any] | None:
    """VecNormalize arguments, or None when the entry does not normalise."""
    norm = hp.get("normalize", False)
    if norm is False:
        return None
    if norm is True:
        return {}
    if isinstance(norm, str):
        return ast.literal_eval(norm) if norm.startswith("{") else {}
    return dict(norm)
