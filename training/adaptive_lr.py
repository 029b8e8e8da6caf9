"""A learning rate adapted to the measured KL divergence of each PPO update (not in SB3).

The massively parallel recipe (Rudin et al., "Learning to walk in minutes using massively parallel
deep RL", 2021) lets the policy's step size steer the learning rate: after each update, if the KL
divergence between the policy that collected the rollout and the updated one is below half the
target, the rate grows by ``factor``; above twice the target, it shrinks by ``factor``; it stays
between ``lr_min`` and ``lr_max``.

:class:`AdaptiveKL` is an SB3 callback for PPO.  The KL it reads is SB3's own ``train/approx_kl``
(the mean over the last epoch's minibatches of ``(r - 1) - log r``, ``r`` the probability ratio to
the collecting policy: the whole update's divergence).  The rate it sets is the model's own
schedule (the entry's ``learning_rate``, constant or ``lin_``) times an adapted factor, so with a
constant ``learning_rate`` it is the recipe's rate and with ``lin_`` it still decays to 0 (the
bounds then hold the undecayed rate, the schedule's start times the factor).  It
replaces ``model.lr_schedule`` by an :class:`AdaptedSchedule` for the run; a saved model holds
the entry's own ``learning_rate`` (SB3 rebuilds the schedule from it on load), so a resumed run
adapts again from the entry's rate.

In a hyperparameter entry it is rl-zoo3's ``callback`` key, which both ``training.train`` and
``python -m rl_zoo3.train`` read (rl-zoo3 imports the class by its dotted name, so run it from
this checkout's root)::

    callback:
      - training.adaptive_lr.AdaptiveKL:
          target_kl: 0.01
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

KL_KEY = "train/approx_kl"


def adapt(lr: float, kl: float, target_kl: float, factor: float, lr_min: float, lr_max: float):
    """The recipe's rule: ``lr * factor`` when ``kl < target_kl / 2``, ``lr / factor`` when
    ``kl > 2 * target_kl``, else ``lr``; clamped to ``[lr_min, lr_max]``."""
    if kl < target_kl / 2:
        lr *= factor
    elif kl > 2 * target_kl:
        lr /= factor
    return min(max(lr, lr_min), lr_max)


class AdaptedSchedule:
    """``base(progress_remaining) * scale``: the model's schedule with the adapted factor."""

    def __init__(self, base, scale: float = 1.0):
        self.base = base
        self.scale = scale

    def __call__(self, progress_remaining: float) -> float:
        return float(self.base(progress_remaining)) * self.scale

    def __repr__(self) -> str:
        return f"AdaptedSchedule({self.base!r}, scale={self.scale:.4g})"


class AdaptiveKL(BaseCallback):
    """Adapt PPO's learning rate after every update from the update's KL divergence (:func:`adapt`),
    by scaling the model's schedule; the scale and the KL go to the logger as
    ``train/lr_scale``."""

    def __init__(
        self,
        target_kl: float = 0.01,
        factor: float = 1.5,
        lr_min: float = 1e-5,
        lr_max: float = 1e-2,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if not (target_kl > 0 and factor > 1 and 0 < lr_min <= lr_max):
            raise ValueError(
                f"AdaptiveKL needs target_kl > 0, factor > 1, 0 < lr_min <= lr_max; got "
                f"{target_kl=}, {factor=}, {lr_min=}, {lr_max=}"
            )
        self.target_kl = target_kl
        self.factor = factor
        self.lr_min = lr_min
        self.lr_max = lr_max
        self.schedule: AdaptedSchedule | None = None
        self._seen_updates = 0

    def _on_training_start(self) -> None:
        schedule = self.model.lr_schedule
        if not isinstance(schedule, AdaptedSchedule):  # a resumed model keeps its adapted one
            schedule = AdaptedSchedule(schedule)
            self.model.lr_schedule = schedule
        self.schedule = schedule
        self._seen_updates = self.model._n_updates

    def _on_rollout_start(self) -> None:
        # Called after the previous update (train() records the KL; no dump comes in between).
        if self.model._n_updates == self._seen_updates:
            return  # no update since the last look (the first rollout)
        self._seen_updates = self.model._n_updates
        kl = self.model.logger.name_to_value.get(KL_KEY)
        if kl is None:
            return
        initial = float(self.schedule.base(1.0))  # the bounds hold the undecayed rate
        lr = adapt(
            initial * self.schedule.scale,
            float(kl),
            self.target_kl,
            self.factor,
            self.lr_min,
            self.lr_max,
        )
        self.schedule.scale = lr / initial
        self.model.logger.record("train/lr_scale", self.schedule.scale)

    def _on_step(self) -> bool:
        return True
