"""Recipe: torchrl's ``PettingZooWrapper`` on navgame (parallel and AEC, with and without the robot agent),
``check_env_specs``, and a random-policy collector.

Needs the ``torchrl`` extra (torchrl 0.15 / tensordict 0.15 work with torch 2.13). torchrl stacks every
``infos`` value into a tensor, so navgame's infos must be numeric: ``outcome`` is an int code
(``OUTCOME_NAMES[code]`` gives its name); torchrl stores infos as float32.
"""

from __future__ import annotations

import numbers
import time

import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from navgame.envs import env as aec_env  # noqa: E402
from navgame.envs import parallel_env  # noqa: E402
from navgame.sim import OUTCOME_NAMES, TIMEOUT  # noqa: E402

try:  # torchrl >= 0.14 renamed SyncDataCollector to Collector (0.15 has no SyncDataCollector)
    from torchrl.collectors import Collector
except ImportError:  # pragma: no cover - older torchrl
    from torchrl.collectors import SyncDataCollector as Collector

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version")


def _wrap(parallel: bool, **kwargs):  # type: ignore[no-untyped-def]
    kwargs.setdefault("max_steps", 50)
    base = parallel_env("swarm4", **kwargs) if parallel else aec_env(scenario="swarm4", **kwargs)
    # AEC: one agent acts per step, so torchrl needs the action mask (use_mask=True)
    return PettingZooWrapper(env=base, return_state=True, use_mask=not parallel)


CASES = {
    "parallel": (True, {}),
    "aec": (False, {}),
    "parallel_robot_agent": (True, {"robot_agent": True}),
    "aec_robot_agent": (False, {"robot_agent": True}),
    "parallel_robot_vs_adversary": (True, {"robot_agent": True, "adversary": "scenario"}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_check_env_specs(case: str) -> None:
    parallel, kwargs = CASES[case]
    env = _wrap(parallel, **kwargs)
    check_env_specs(env, seed=0)
    groups = env.group_map
    agents = [a for members in groups.values() for a in members]
    assert ("robot" in agents) == bool(kwargs.get("robot_agent"))
    env.close()


def test_infos_are_numeric() -> None:
    """What torchrl needs (a str ``outcome`` made ``PettingZooWrapper`` raise
    ``TypeError: new(): invalid data type 'str'`` in ``_init_env``)."""
    env = parallel_env("swarm4", max_steps=3)
    _, infos = env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    for info in infos.values():
        assert all(isinstance(v, numbers.Number) for v in info.values()), info
        assert OUTCOME_NAMES[info["outcome"]] == "timeout"
        torch.as_tensor(list(info.values()))


def test_random_collector_few_hundred_frames() -> None:
    t0 = time.perf_counter()
    collector = Collector(lambda: _wrap(True), policy=None, frames_per_batch=100, total_frames=300)
    frames = 0
    outcomes: set[int] = set()
    dones = 0
    for td in collector:
        frames += td.numel()
        outcomes |= {int(v) for v in td["next", "obstacle", "info", "outcome"].unique()}
        dones += int(td["next", "done"].sum())
        assert td["obstacle", "observation"].shape[-2:] == (4, 18)
    collector.shutdown()
    assert frames == 300
    assert dones >= 1 and TIMEOUT in outcomes  # max_steps=50: at least the timeouts
    assert all(o in OUTCOME_NAMES for o in outcomes)
    print(f"collected {frames} frames in {time.perf_counter() - t0:.2f} s, outcomes {sorted(outcomes)}")
