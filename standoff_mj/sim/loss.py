"""Wiring of the loss-handling blocks a scenario asks for (``[initiation]``, ``[search]``).

Called by :func:`standoff_mj.sim.rollout.build_rollout` after it has built the blocks; it
wraps only blocks the composition root built itself (a block you pass is flown as given):

* ``initiation.enabled``: our :class:`~standoff_mj.estimation.ekf.TargetEKF` inside a
  :class:`~standoff_mj.estimation.initiation.GatedInitiation` (M-of-N confirmation, clutter
  map).
* ``search.enabled``: our :class:`~standoff_mj.guidance.law.GuidanceLaw` inside a
  :class:`~standoff_mj.guidance.search.SearchGuidance` reading the estimator, and our camera
  inside a :class:`~standoff_mj.guidance.search.ScanningSensor` (the gimbal scans the search
  region; ``target_los`` logged by ray casts, :mod:`standoff_mj.sensing.occlusion`).
"""

from __future__ import annotations

from standoff_mj.estimation.ekf import TargetEKF
from standoff_mj.estimation.initiation import GatedInitiation
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.guidance.search import ScanningSensor, SearchGuidance
from standoff_mj.sensing.occlusion import LineOfSight
from standoff_mj.world.roads import road_centrelines

__all__ = ["wrap_loss_handling", "search_on_shared", "SharedEstimate"]


def wrap_loss_handling(scenario, sim, guidance, estimator, sensor, *, ours: set[str]):
    """``(guidance, estimator, sensor)`` with the scenario's loss handling around the blocks
    named in ``ours`` (those the composition root built: "guidance", "estimator",
    "sensor")."""
    s = scenario
    if s.initiation.enabled and "estimator" in ours and isinstance(estimator, TargetEKF):
        estimator = GatedInitiation(estimator, s.initiation)
        if s.initiation.road_gate_m > 0.0:
            estimator.roads = tuple(map(tuple, road_centrelines(sim.model).tolist()))
    if s.search.enabled and "guidance" in ours and isinstance(guidance, GuidanceLaw):
        guidance = SearchGuidance(guidance, estimator, s.search)
        if "sensor" in ours and sensor is not None:
            # The rays leave from this vehicle's camera: its own body is not an obstacle.
            los = LineOfSight(sim.model, sim.data, vehicle_body=sim.vehicle_body)
            dz = sim.target_center_offset[2]
            roads = road_centrelines(sim.model) if s.search.pattern == "road" else ()
            sensor = ScanningSensor(sensor, guidance, s.search, line_of_sight=los, center_dz=dz,
                                    roads=roads)  # fmt: skip
    return guidance, estimator, sensor


class SharedEstimate:
    """A fleet's shared (fused) estimate as the estimator a vehicle's search reads: its
    ``estimate()`` is ``shared``'s (what the vehicle flies on), ``tentative`` the vehicle's
    own initiation's candidate (what its gimbal looks at again), if it has one."""

    def __init__(self, own, shared) -> None:
        self.own, self.shared = own, shared

    def estimate(self):
        return self.shared.estimate()

    @property
    def tentative(self):
        return getattr(self.own, "tentative", None)


def search_on_shared(guidance, shared) -> None:
    """Make our :class:`~standoff_mj.guidance.search.SearchGuidance` (any other guidance is
    left alone) decide its phase on ``shared``'s estimate (a fleet's fusion)."""
    if isinstance(guidance, SearchGuidance) and not isinstance(guidance.estimator, SharedEstimate):
        guidance.estimator = SharedEstimate(guidance.estimator, shared)
