import os

# Windows (render_mode="human") open on SDL's dummy driver: no display is needed.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
# Kernels compiled where they are first used, not in the background with the numpy driver
# standing in (mech_envs.background): every test's steps on the driver it means to test, whatever
# the cache holds.  tests/test_background.py tests the background compilation.
os.environ.setdefault("MECH_ENVS_COMPILE", "wait")

import gymnasium  # noqa: E402
import gymnasium.envs.registration  # noqa: E402
import gymnasium.wrappers.common  # noqa: E402
import pytest  # noqa: E402

# Importing rl_zoo3 (pytest.importorskip in the training tests) replaces Gymnasium's TimeLimit
# for the whole process with one that does not truncate a step that also terminates: the tests
# after it would then hold our vector envs (which truncate as Gymnasium's TimeLimit does) to it.
_TIME_LIMIT = gymnasium.wrappers.TimeLimit
_TIME_LIMIT_PLACES = (gymnasium.wrappers, gymnasium.wrappers.common, gymnasium.envs.registration)


@pytest.fixture(autouse=True)
def _gymnasium_time_limit():
    yield
    for module in _TIME_LIMIT_PLACES:
        if getattr(module, "TimeLimit", _TIME_LIMIT) is not _TIME_LIMIT:
            module.TimeLimit = _TIME_LIMIT
