"""The assembly task through dm_env: dm_env's own environment tests, a random agent, and the
scripted assembly driven through actions alone."""

from __future__ import annotations

import math

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from bt_assembly.environment import AssemblyEnvironment, ScriptedAssemblyPolicy


def random_action(env: AssemblyEnvironment, rng: np.random.Generator) -> dict:
    return {name: np.asarray(rng.uniform(spec.minimum, spec.maximum), spec.dtype)
            .reshape(spec.shape) for name, spec in env.action_spec().items()}


class AssemblyEnvironmentTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's contract: reset and step return valid time steps, LAST is followed by FIRST."""

    def make_object_under_test(self):
        self.rng = np.random.default_rng(0)
        return AssemblyEnvironment(seed=3, time_limit_s=0.5)  # 10 steps: truncation is tested

    def make_action(self):
        return random_action(self.environment, self.rng)

    def make_action_sequence(self):
        for _ in range(25):
            yield self.make_action()


def test_a_random_agent_gets_valid_observations_and_is_truncated():
    env = AssemblyEnvironment(seed=5, time_limit_s=3.0, images=True, image_size=(48, 64))
    rng = np.random.default_rng(1)
    timestep = env.reset()
    spec = env.observation_spec()
    steps = 0
    while not timestep.last():
        timestep = env.step(random_action(env, rng))
        steps += 1
        for name, value in timestep.observation.items():
            spec[name].validate(value)
        assert math.isfinite(timestep.reward)
    assert steps == 60 and timestep.discount == 1.0  # truncated at the time limit, not ended
    assert timestep.observation["wrist_rgb"].shape == (48, 64, 3)
    env.close()


def test_the_scripted_assembly_runs_through_dm_env():
    env = AssemblyEnvironment(seed=1)
    policy = ScriptedAssemblyPolicy()
    timestep, rewards = env.reset(), []
    while not timestep.last():
        timestep = env.step(policy(timestep))
        rewards.append(timestep.reward)
    assert env.judgement() == {"latched": True, "pushed": True, "not_dropped": True}
    assert timestep.step_type == dm_env.StepType.LAST and timestep.discount == 0.0
    assert sum(rewards) == pytest.approx(1.0) and min(rewards) >= -1e-9
    assert env.world.time_s < 40.0
    assert env.step(policy(timestep)).first()  # the next step starts episode seed 2
    assert env.episodes == 2


def test_episodes_are_reproducible_from_the_seed():
    def observations(seed):
        env = AssemblyEnvironment(seed=seed, time_limit_s=0.5)
        rng = np.random.default_rng(7)
        timestep, out = env.reset(), []
        while not timestep.last():
            timestep = env.step(random_action(env, rng))
            out.append(np.concatenate([timestep.observation["joint_positions"],
                                       timestep.observation["block_poses"].ravel()]))
        return np.array(out)

    np.testing.assert_array_equal(observations(4), observations(4))
    assert not np.array_equal(observations(4), observations(6))
