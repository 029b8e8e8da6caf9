"""The native vector envs stepped on several threads (mech_envs.threads): the same results, bit for
bit, for any number of threads and any split of the rows, with resets, randomised arguments and
a drifting challenge; the argument reaches the batch from ``gym.make_vec`` and SB3's adapter; a
forked child steps a batch its parent made."""

import multiprocessing

import gymnasium as gym
import numpy as np
import pytest

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs import fast, threads
from mech_envs.sb3 import make_sb3_vec_env

pytestmark = pytest.mark.skipif(not fast.ENABLED, reason="threads step the compiled driver only")

# a rigid body (with a drifting challenge), a Lagrangian system with randomised arguments, a
# gravitation task, each with episodes short enough that rows reset during the rollout
CASES = [
    ("mech_envs/IntermediateAxis-v0", {"challenge": "hard", "max_episode_steps": 17}),
    ("mech_envs/SlidingWedge-Randomized-v0", {"max_episode_steps": 23}),
    ("mech_envs/KeplerTransfer-v0", {"max_episode_steps": 11}),
]


def rollout(env_id, kwargs, num_threads, num_envs=37, steps=40):
    envs = gym.make_vec(env_id, num_envs=num_envs, num_threads=num_threads, **kwargs)
    observation, info = envs.reset(seed=5)
    envs.action_space.seed(1)
    actions = [envs.action_space.sample() for _ in range(steps)]
    record = [observation]
    for t, action in enumerate(actions):
        if t == 3:  # every third row anew: the rows' episodes end at different steps from here
            observation, info = envs.reset(options={"reset_mask": np.arange(num_envs) % 3 == 0})
            record += [observation] + [
                np.asarray(v) for k, v in sorted(info.items()) if k[0] != "p"
            ]
        observation, reward, terminated, truncated, info = envs.step(action)
        record += [observation, reward, terminated, truncated]
        record += [np.asarray(v) for k, v in sorted(info.items()) if k != "parameters"]
    used = envs.unwrapped.episodes._blocks
    envs.close()
    return record, (1 if used is None else used.threads)


@pytest.mark.parametrize(("env_id", "kwargs"), CASES, ids=[c[0].split("/")[1] for c in CASES])
def test_any_number_of_threads_gives_the_same_rollout_bit_for_bit(monkeypatch, env_id, kwargs):
    """With the resets of some rows drawn while the threads step the others (next-step autoreset)."""
    monkeypatch.setattr(threads, "MIN_ROWS_PER_THREAD", 4)  # 3 or 4 threads, blocks of 2-4 rows
    overlapped = []
    block_step = threads.RowBlocks.step

    def counted(self, *args):
        overlapped.append(args[-1] is not None)  # resets handed to the threads' step to draw
        return block_step(self, *args)

    monkeypatch.setattr(threads.RowBlocks, "step", counted)
    one, used_one = rollout(env_id, kwargs, 1)
    for count in (3, 4):
        overlapped.clear()
        many, used = rollout(env_id, kwargs, count)
        assert (used_one, used) == (1, count) and any(overlapped)
        assert len(many) == len(one)
        for a, b in zip(one, many):
            np.testing.assert_array_equal(a, b)


def test_a_ctrl_c_while_the_resets_are_drawn_leaves_the_batch_as_one_thread_does(monkeypatch):
    """A KeyboardInterrupt in the resets' draws (drawn beside the threads' step) is raised once the
    step has ended, where one thread raises it (reset_rows after the step): the same states, step
    counts and observations, and the rollout goes on alike."""
    monkeypatch.setattr(threads, "MIN_ROWS_PER_THREAD", 4)
    from mech_envs.vector import BatchedEpisodes

    prepare = BatchedEpisodes.prepare_rows
    interrupt = {"at": None}

    def interrupted(self, rows, *args, **kwargs):
        if interrupt["at"] == "now":
            interrupt["at"] = "done"
            raise KeyboardInterrupt
        return prepare(self, rows, *args, **kwargs)

    monkeypatch.setattr(BatchedEpisodes, "prepare_rows", interrupted)
    seen = []
    for count in (1, 3):
        envs = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=37, num_threads=count)
        envs.reset(seed=5, options={})
        envs.reset(options={"reset_mask": np.arange(37) % 3 == 0})
        envs.action_space.seed(1)
        record, raised = [], 0
        for t in range(30):
            action = envs.action_space.sample()
            if t == 12:  # as if every fourth row had ended: they reset in this step, interrupted
                envs.unwrapped._autoreset[::4] = True
                interrupt["at"] = "now"
            try:
                record.append(envs.step(action)[0])
            except KeyboardInterrupt:
                raised += 1
            episodes = envs.unwrapped.episodes
            record += [episodes.states.copy(), episodes.elapsed.copy(), episodes.observations()]
        assert raised == 1 and interrupt["at"] == "done"
        seen.append(record)
        interrupt["at"] = None
    for a, b in zip(*seen):
        np.testing.assert_array_equal(a, b)


def test_the_thread_count_follows_the_cores_and_the_batch():
    cores = threads.available_cores()
    rows = threads.MIN_ROWS_PER_THREAD
    assert threads.threads_for(None, 64 * rows) == min(cores, 64)
    assert threads.threads_for(3, 64 * rows) == 3
    assert threads.threads_for(8, 2 * rows + 1) == 2  # each thread keeps its minimum of rows
    assert threads.threads_for(None, rows - 1) == 1
    blocks = threads.RowBlocks(30, 2)  # the threads take BLOCKS_PER_THREAD blocks each, in turn
    assert threads.BLOCKS_PER_THREAD == 4 and blocks.threads == 2
    assert blocks.bounds == [
        (0, 4),
        (4, 8),
        (8, 11),
        (11, 15),
        (15, 19),
        (19, 22),
        (22, 26),
        (26, 30),
    ]
    assert threads.RowBlocks(5, 2).bounds == [(k, k + 1) for k in range(5)]


@pytest.mark.parametrize("bad", [0, -2, 1.5, "2"])
def test_a_bad_thread_count_is_refused_by_name(bad):
    with pytest.raises((ValueError, TypeError), match="num_threads"):
        gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=4, num_threads=bad)


def test_the_argument_reaches_the_batch_through_both_front_doors(monkeypatch):
    monkeypatch.setattr(threads, "MIN_ROWS_PER_THREAD", 8)
    envs = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=16, num_threads=2)
    assert envs.unwrapped.episodes.num_threads == 2
    venv = make_sb3_vec_env("mech_envs/IntermediateAxis-v0", n_envs=16, seed=0, num_threads=2)
    assert venv.episodes.num_threads == 2
    venv.reset()
    venv.step(np.zeros((16, 3)))
    assert venv.episodes._blocks.threads == 2
    small = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=15, num_threads=2)
    assert small.unwrapped.episodes.num_threads == 1  # too few rows for two blocks of 8


def test_the_numpy_reference_driver_is_stepped_on_one_thread(monkeypatch):
    monkeypatch.setattr(threads, "MIN_ROWS_PER_THREAD", 4)
    envs = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=16, num_threads=2)
    envs.reset(seed=0)
    episodes = envs.unwrapped.episodes
    assert episodes._row_blocks() is not None
    episodes.compiled.releases_gil = False  # as the reference driver's CompiledStep says
    episodes._blocks = None
    assert episodes._row_blocks() is None


def _step_in_child(envs, queue):
    observation, *_ = envs.step(np.zeros(envs.action_space.shape))
    queue.put(observation)


def test_a_forked_child_steps_a_batch_its_parent_stepped_on_threads(monkeypatch):
    monkeypatch.setattr(threads, "MIN_ROWS_PER_THREAD", 4)
    envs = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=16, num_threads=2)
    envs.reset(seed=0)
    envs.step(np.zeros(envs.action_space.shape))  # the parent's pool exists now
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_step_in_child, args=(envs, queue))
    child.start()
    from_child = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0
    observation, *_ = envs.step(np.zeros(envs.action_space.shape))
    np.testing.assert_array_equal(from_child, observation)
