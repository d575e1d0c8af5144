"""Faults in flight (issue #27): specified as scenario data (:mod:`.spec`), injected around
each vehicle's blocks (:mod:`.inject`), detected by monitors, scored from the log
(:mod:`.score`). docs/faults.md."""

from standoff_mj.faults.spec import KINDS, FaultSpec

__all__ = ["FaultSpec", "KINDS"]
