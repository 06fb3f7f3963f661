"""estimation.motion_model as a plug-in (``MODULE:ATTR``, ``base.MotionModel``): the
constant-velocity model written to the contract gives the built-in's estimates; a random walk
gives the variance its formula says; bad names are located errors."""

from __future__ import annotations

import importlib
import sys

import numpy as np
import pytest

import acomms_sim
from acomms_sim.scenario import ScenarioError, load_scenario

MODELS = '''\
import numpy as np
from pydantic import BaseModel, ConfigDict


class RandomWalk:
    """Position only, a random walk of q m^2/s per axis."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        q: float = 0.01

    dim_x = 3

    def __init__(self, params):
        self.q = params.q

    def initial(self, start_state):
        return start_state[:3].copy(), np.eye(3) * 0.25

    def predict(self, X, P, dt_s):
        P += self.q * dt_s * np.eye(3)

    def delayed_position(self, x, delay_s):
        return x.copy(), np.eye(3)


class NoPredict:
    class Params(BaseModel):
        pass

    dim_x = 3


class NeedsAValue:
    class Params(BaseModel):
        q: float

    dim_x = 3

    def initial(self, s): ...
    def predict(self, X, P, dt): ...
    def delayed_position(self, x, d): ...
'''


@pytest.fixture()
def models(tmp_path, monkeypatch):
    (tmp_path / "mm_models.py").write_text(MODELS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "mm_models", raising=False)
    importlib.invalidate_caches()


def test_constant_velocity_through_the_contract_equals_the_built_in():
    # the bank predicts a plug-in one step at a time, the built-in a silent stretch at once:
    # the same model (exact discretisation), so the same estimates to rounding
    runs = [acomms_sim.run(load_scenario("paper-fig4", ["duration=30",
                                                        f"estimation.motion_model={m}"]))
            for m in ("constant_velocity", "acomms_sim.agent.estimation.base:ConstantVelocity")]
    a, b = (r.estimates()[["x", "y", "z", "var_x", "var_y", "cov_xy"]].to_numpy() for r in runs)
    assert a.shape == b.shape and len(a) > 1000
    assert np.abs(a - b).max() < 1e-9


def test_a_random_walk_grows_its_variance_by_q_per_second(models):
    # auv2 never transmits: the others never update their filter of it, whose variance is
    # then P0 + q t per axis: 0.25 + 0.01 t
    s = load_scenario("paper-fig4", ["duration=10", "estimation.motion_model=mm_models:RandomWalk",
                                     "comms.dropouts=[{node: auv2, start: 0}]"])
    est = acomms_sim.run(s).estimates()
    silent = est[est.subject == "auv2"]
    assert set(silent.observer) == {"auv1", "auv3"}
    assert np.allclose(silent.var_x, 0.25 + 0.01 * silent.t, atol=1e-12)
    assert np.allclose(silent.cov_xy, 0.0)
    # auv1's messages do update auv3's filter of it: once a second, each fused with a
    # measurement variance of about 0.04 m^2 (the sender's 0.2 m navigation error), so the
    # variance stays below it, against the silent filter's 0.35
    heard = est[(est.subject == "auv1") & (est.observer == "auv3") & (est.t > 5)]
    assert (heard.var_x < 0.04).all()


@pytest.mark.parametrize(("name", "needle"), [
    ("closed_lop", "unknown kind 'closed_lop'; did you mean 'closed_loop'?"),
    ("mm_models:NoPredict", "has no method initial()"),
    ("mm_models:NeedsAValue", "without defaults for every field"),
    ("mm_models:Nowhere", "has no attribute 'Nowhere'"),
])
def test_bad_motion_models_are_located_errors(models, name, needle):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-fig4", [f"estimation.motion_model={name}"])
    lines = [str(i) for i in info.value.issues]
    assert any(": estimation.motion_model: " in line and needle in line for line in lines), lines
