"""Issue #24.3: a run's memory and disk estimate bounds the real one, and the kinematic
models refuse a run that cannot fit before doing any work."""

import math
import time
import tracemalloc

import pytest

from standoff_mj.guidance.law import GuidanceParams
from standoff_mj.sim import budget, kinematic
from standoff_mj.sim.rollout import build_rollout, run_kinematic
from standoff_mj.world.target import Stationary


@pytest.mark.parametrize(
    "preset", ["paper-2d-static", "paper-2d-static-real", "coop-3d", "coop-street-real"]
)
def test_log_estimate_bounds_the_6dof_buffer(scenario, preset):
    """The estimate has at least the buffer's rows and columns (navigation, EKF covariance
    and fleet included), and at most BLOCK_COLUMNS more per copy of the block columns (one,
    or 1 + N in a fleet, whose blocks' columns are stacked per vehicle): not a blanket
    over-estimate."""
    s = scenario(preset, "duration=2")
    f = budget.footprint(s)
    buf = build_rollout(s).buf
    assert f.log_samples >= buf.rows.shape[0]
    v = s.vehicles.count
    copies = 1 + v if v > 1 else 1
    assert buf.width <= f.log_columns <= buf.width + budget.BLOCK_COLUMNS * copies
    log_bytes = buf.rows.nbytes + buf.event_rows.nbytes
    assert f.disk >= log_bytes and f.memory >= budget.LOG_COPIES * log_bytes


def _peak(s) -> int:
    tracemalloc.start()
    try:
        run_kinematic(s)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("preset", ["paper-2d-static", "coop-2d-moving"])
def test_kinematic_estimate_bounds_the_measured_growth(scenario, preset):
    """Peak memory per step (the slope between two durations, so imports and caches cancel)
    stays under the estimate's: the constants in sim/budget.py are upper bounds."""
    runs = [scenario(preset, 'model="kinematic"', f"duration={d}") for d in (50, 250)]
    _peak(runs[0])  # warm: first-call caches are not per step
    p0, p1 = _peak(runs[0]), _peak(runs[1])
    f0, f1 = budget.footprint(runs[0]), budget.footprint(runs[1])
    steps = f1.steps - f0.steps
    # Measured 464 B/step (one vehicle) and 712 (three); the estimate is >= 1.4x that.
    assert (p1 - p0) / steps <= (f1.memory - f0.memory) / steps


def test_kinematic_models_refuse_a_run_that_cannot_fit(monkeypatch):
    """MemoryError before the loop (it grew ~30 MB/s until killed), for every model."""
    params = GuidanceParams(radius=200.0, speed=20.0, dimension=2)
    target = Stationary((0.0, 0.0, 0.0))
    t0 = time.perf_counter()
    with pytest.raises(MemoryError, match="100000000001 steps"):
        kinematic.simulate_point_mass(params, target, (600.0, 0.0, 100.0), duration=1e9)
    with pytest.raises(MemoryError, match="would need about"):
        kinematic.simulate_unicycle(params, target, (600.0, 0.0), duration=1e9)
    assert time.perf_counter() - t0 < 1.0  # arithmetic only; 1 s is room for a busy VM
    # A small run that needs more than the memory the machine reports is refused too.
    monkeypatch.setattr(budget, "available_memory", lambda: 1_000_000)
    with pytest.raises(MemoryError):
        kinematic.simulate_point_mass(params, target, (600.0, 0.0, 100.0), duration=100.0)
    log = kinematic.simulate_point_mass(params, target, (600.0, 0.0, 100.0), duration=5.0)
    assert len(log.t) == 501  # 501 steps x 384 B fit in 0.8 MB


def test_the_power_train_columns_are_the_rotor_blocks():
    """budget.POWER_COLUMNS (kept in the light budget module) is the rotor block's declared
    power-train columns, counted: a column added there must be counted here."""
    from standoff_mj.world.rotors import _POWER_COLUMNS

    assert budget.POWER_COLUMNS == sum(math.prod(sh) for sh in _POWER_COLUMNS.values())
