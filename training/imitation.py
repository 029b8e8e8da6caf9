"""A policy that starts from the classical controller: DAgger, then PPO on the task's reward.

Where PPO from scratch finds no success to learn from (ThreeBodyTransfer-v0: no captures in
millions of steps — the transfer needs a timed departure, a long coast and a brake at the Moon,
in that order), :class:`ImitateReference` gives it a start.  Before PPO's first rollout it fits the
policy's mean action to the task's classical controller
(:func:`mech_envs.controllers.classical_controller`, a memoryless law of the observation) by DAgger
(Ross, Gordon & Bagnell, "A reduction of imitation learning and structured prediction to no-regret
online learning", AISTATS 2011): the first round executes the controller's actions, every later
round the policy's own (deterministic), and every visited observation is labelled with the
controller's action, so the policy learns to recover from its own mistakes; the best round's
policy is kept.  It then fits the value
net to the discounted (normalised) returns of the policy's stochastic rollouts, so that PPO's first
updates see a critic of this policy rather than of a random one.  PPO then trains on the task's
reward alone.

It runs inside ``learn`` as a callback (rl-zoo3's ``callback`` key, so ``python -m rl_zoo3.train``
reads the same entry), through the training env itself: the imitation's wall time is training wall
time, and its env steps count in ``model.num_timesteps`` — the budget includes them.  The
observation and reward statistics of ``VecNormalize`` are those of the controller's flight (round 0),
frozen from then on, PPO's training included: the policy is fitted to them.  ``record`` holds
what it did (steps, wall time, each round's success and each fit's error, the round kept).
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from mech_envs.controllers import classical_controller


class ImitateReference(BaseCallback):
    """DAgger toward the classical controller before PPO's first rollout, then a value fit.

    Round 0 flies the controller for ``steps`` steps in every sub-env; each later round (of
    ``rounds``) first fits the policy's mean action to all labels so far (``epochs`` passes of least
    squares, minibatches of ``batch_size``, Adam at ``learning_rate``), then resets the env and
    flies that policy (deterministic) for ``steps`` steps.  A round's success is the share of its
    first episodes (one a sub-env, from the reset) that succeeded within ``steps``; the policy of
    the best round is kept (DAgger's guarantee is for the best of its policies, and a chaotic task
    does not rank them by their fit's error).  Then ``value_steps`` steps of the stochastic policy,
    with the action noise set to ``log_std``, fit the value net (``value_epochs`` passes); only the
    first ``value_steps - tail`` steps' returns are used, ``tail`` = the horizon 1 / (1 - gamma),
    so that the returns cut at the rollout's end are not fitted.  ``controller``: keyword arguments
    of the classical controller (its gains: a law a network can learn may differ from the best one).
    ``aggregate=False``: every fit continues on the controller's own episodes alone (behaviour
    cloning, its rounds choosing among successive fits by their episodes' success): where the
    policy's off-course states carry labels that cost the fit its precision on course.
    ``action_gain``: the labels are the controller's actions times this: where the env saturates
    the action's size (a thrust of ``min(|a|, 1)``), a gain above 1 keeps the fit's small errors of
    size from weakening a full thrust (an error of direction costs only its cosine).
    """

    def __init__(
        self,
        rounds: int = 4,
        steps: int = 1500,
        epochs: int = 15,
        batch_size: int = 1024,
        learning_rate: float = 1e-3,
        log_std: float = -2.0,
        value_steps: int = 3000,
        value_epochs: int = 10,
        controller: dict | None = None,
        action_gain: float = 1.0,
        aggregate: bool = True,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if rounds < 1 or steps < 1 or epochs < 1:
            raise ValueError(
                f"rounds, steps and epochs must be >= 1, got {rounds}, {steps}, {epochs}"
            )
        self.rounds, self.steps, self.epochs = int(rounds), int(steps), int(epochs)
        self.batch_size, self.learning_rate = int(batch_size), float(learning_rate)
        self.log_std, self.value_steps, self.value_epochs = (
            float(log_std),
            int(value_steps),
            int(value_epochs),
        )
        self.controller_gains = dict(controller or {})
        self.action_gain, self.aggregate = float(action_gain), bool(aggregate)
        self.record: dict = {}

    # ----- the training env, seen raw and normalised -------------------------------------------
    def _raw(self, obs: np.ndarray) -> np.ndarray:
        env = self.training_env
        return env.get_original_obs() if isinstance(env, VecNormalize) else obs

    def _normalised(self, raw: np.ndarray) -> np.ndarray:
        env = self.training_env
        return env.normalize_obs(raw) if isinstance(env, VecNormalize) else raw

    def _tensor(self, array: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=np.float32), device=self.model.device)

    def _mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        policy = self.model.policy
        features = policy.extract_features(obs, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features))

    def _step(self, obs, actions):
        obs, rewards, dones, infos = self.training_env.step(actions)
        self.model.num_timesteps += self.training_env.num_envs
        return obs, rewards, dones, infos

    # ----- the two fits --------------------------------------------------------------------------
    def _regress(self, params, predict, inputs, targets, epochs: int, seed: int) -> float:
        """Least squares of ``predict(inputs)`` on ``targets`` over ``params``: ``epochs`` passes of
        Adam in shuffled minibatches; returns the final mean squared error."""
        optimizer = torch.optim.Adam(params, lr=self.learning_rate)
        generator = torch.Generator().manual_seed(int(self.model.seed or 0) + seed)
        for _ in range(epochs):
            order = torch.randperm(len(inputs), generator=generator)
            for start in range(0, len(inputs), self.batch_size):
                batch = order[start : start + self.batch_size]
                loss = torch.mean((predict(inputs[batch]) - targets[batch]) ** 2)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
        with torch.no_grad():
            return float(torch.mean((predict(inputs) - targets) ** 2))

    def _fit_policy(self, raw_obs: np.ndarray, labels: np.ndarray) -> float:
        """The policy's mean action onto the labels (the actor's layers only)."""
        policy = self.model.policy
        params = [
            *policy.pi_features_extractor.parameters(),
            *policy.mlp_extractor.policy_net.parameters(),
            *policy.action_net.parameters(),
        ]
        obs, target = self._tensor(self._normalised(raw_obs)), self._tensor(labels)
        return self._regress(params, self._mean_action, obs, target, self.epochs, 0)

    def _fit_value(self, obs_seen: np.ndarray, returns: np.ndarray) -> float:
        """The value net onto the returns (the critic's layers only)."""
        policy = self.model.policy
        params = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
        if not policy.share_features_extractor:
            params += [*policy.vf_features_extractor.parameters()]
        obs, target = self._tensor(obs_seen), self._tensor(returns)

        def values(x):
            return policy.predict_values(x).flatten()

        return self._regress(params, values, obs, target, self.value_epochs, 1)

    # ----- the callback ----------------------------------------------------------------------------
    def _on_training_start(self) -> None:
        if self.model.num_timesteps > 0:
            return  # a resumed run: its policy has been through this already
        begin = time.perf_counter()
        steps_before = self.model.num_timesteps
        controller = classical_controller(self.training_env, **self.controller_gains)
        obs = self.model._last_obs
        seen, labels, errors, success = [], [], [], []
        best = None  # (success of its round, the round, its parameters)
        for round_ in range(self.rounds + 1):
            if round_ > 0:  # every round flies whole episodes of one policy from their start
                obs = self.training_env.reset()
            if round_ == 1 and isinstance(self.training_env, VecNormalize):
                # the statistics of the controller's flight, frozen from here on: the policy is
                # fitted to them, and a chaotic task does not forgive inputs that drift under it
                self.training_env.training = False
            obs, succeeded = self._fly(controller, obs, round_ == 0, seen, labels)
            success.append(float(np.mean(succeeded)))
            if round_ > 0 and (best is None or success[-1] > best[0]):
                best = (success[-1], round_, copy.deepcopy(self.model.policy.state_dict()))
            if not self.aggregate and round_ == 0:
                flown = len(seen)  # the controller's own episodes: the only labels fitted
            if round_ < self.rounds:
                kept = slice(None) if self.aggregate else slice(0, flown)
                errors.append(
                    self._fit_policy(np.concatenate(seen[kept]), np.concatenate(labels[kept]))
                )
            if self.verbose:
                print(
                    f"imitation round {round_} ({'controller' if round_ == 0 else 'policy'}): "
                    f"{success[-1]:.0%} of {len(succeeded)} episodes succeeded within "
                    f"{self.steps} steps; {len(seen) * len(obs):,} labels; "
                    f"{time.perf_counter() - begin:.0f} s",
                    flush=True,
                )
        self.model.policy.load_state_dict(best[2])
        with torch.no_grad():
            self.model.policy.log_std.fill_(self.log_std)
        value_error = self._fit_value(*self._value_targets(obs))
        self.record = {
            "steps": int(self.model.num_timesteps - steps_before),
            "wall_s": round(time.perf_counter() - begin, 1),
            "success_per_round": [round(x, 3) for x in success],
            "policy_mse_per_fit": [round(e, 5) for e in errors],
            "kept_round": best[1],
            "value_mse": round(value_error, 5),
        }
        if self.verbose:
            print(f"imitation: {self.record}")

    def _fly(self, controller, obs, expert_flies: bool, seen: list, labels: list):
        """``steps`` steps of every sub-env, the controller's actions (``expert_flies``) or the
        policy's (deterministic), every observation labelled with the controller's action.  Returns
        the last observation and each sub-env's first episode's ``is_success`` (False if it has not
        ended)."""
        n = self.training_env.num_envs
        succeeded, ended = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        for _ in range(self.steps):
            raw = self._raw(obs)
            expert = np.asarray(controller.predict(raw)[0], dtype=np.float32)
            seen.append(raw)
            labels.append(self.action_gain * expert)
            action = expert if expert_flies else self.model.predict(obs, deterministic=True)[0]
            obs, _, dones, infos = self._step(obs, np.clip(action, -1.0, 1.0))
            for i in np.flatnonzero(dones & ~ended).tolist():
                succeeded[i] = bool(infos[i].get("is_success", False))
            ended |= dones
        return obs, succeeded

    def _value_targets(self, obs):
        """The stochastic policy's rollouts: normalised observations and discounted returns."""
        n = self.training_env.num_envs
        seen = np.empty((self.value_steps, n, obs.shape[-1]), dtype=np.float32)
        rewards = np.empty((self.value_steps, n))
        dones = np.empty((self.value_steps, n), dtype=bool)
        for t in range(self.value_steps):
            seen[t] = obs
            action = self.model.predict(obs, deterministic=False)[0]
            obs, rewards[t], dones[t], _ = self._step(obs, action)
        returns = np.zeros((self.value_steps, n))
        following = np.zeros(n)
        for t in range(self.value_steps - 1, -1, -1):
            following = rewards[t] + self.model.gamma * following * ~dones[t]
            returns[t] = following
        self.model._last_obs = obs
        self.model._last_episode_starts = dones[-1]
        kept = max(1, self.value_steps - int(round(1.0 / (1.0 - self.model.gamma))))
        return seen[:kept].reshape(-1, seen.shape[-1]), returns[:kept].reshape(-1)

    def _on_step(self) -> bool:
        return True
