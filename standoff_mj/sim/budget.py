"""What a run will hold in memory and write to disk, estimated from the scenario alone.

Every buffer that grows with ``duration`` is sized before the first step: the 6-DOF log
and detection table are preallocated (:class:`standoff_mj.sim.log.LogBuffer`), the wind
series is drawn for the whole run, the kinematic record has one entry per step. So the
size of a run is known before it starts, and a run that cannot fit is refused instead of
failing at the end (6-DOF) or growing until the machine kills it (kinematic).

The figures are upper bounds [bytes], from the log layout of :mod:`standoff_mj.sim.log`
(columns x samples x 8 bytes) and the constants below, measured on the shipped presets
(``tracemalloc`` peak against duration). Not counted: plots and the video.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from standoff_mj.sim.log import EVENTS, SERIES

if TYPE_CHECKING:
    from standoff_mj.config.scenario import Scenario

__all__ = [
    "Footprint",
    "available_memory",
    "footprint",
    "format_bytes",
    "kinematic_step_bytes",
    "MEMORY_FRACTION",
]

FLOAT = 8  # every log column is float64
# The log is held up to three times at once: the preallocated buffer, its trimmed copy
# (LogBuffer.finish) and the compressed payload while log.npz is written.
LOG_COPIES = 3
# Columns the 6-DOF blocks may declare beyond SERIES and the fleet's (wind 3, rotor speed
# 5, wind estimate 3, initiation 6, search 2: 19) with room for a new one; the two large
# ones are counted only where the scenario turns them on (navigation, EKF covariance).
BLOCK_COLUMNS = 24
NAV_COLUMNS = 3 + 3 + 4 + 81  # nav_pos, nav_vel, nav_quat, nav_cov (navigation.source)
EKF_COV_COLUMNS = 36  # target_est_cov (ekf.log_covariance)
POWER_COLUMNS = 4 + 4 + 1 + 1 + 1 + 1  # throttle, motor_current, battery V, A, SoC, its estimate
FLEET_COLUMNS = 3 + 3 + 1 + 1 + 3  # per vehicle: fleet_pos, _vel, _phase, _speed, _est_pos
# In a fleet every block column is stacked again per vehicle (fleet_<name>, sim.fleet_log),
# the SERIES ones the blocks fill included (rotor_cmd 4, gimbal 2).
STACKED_SERIES_COLUMNS = 4 + 2
# The further vehicles' detection events: fleet_detections (7) and fleet_det_ground (3).
FLEET_EVENT_COLUMNS = 7 + 3
# A fleet's wind at every vehicle (fleet_wind, world.wind.WindField), per vehicle.
FLEET_WIND_COLUMNS = 3
# The wind series (3 columns) and the Dryden draws it is made from, per wind sample.
WIND_SAMPLE_BYTES = 96
# The kinematic models' full-rate record (positions, velocities, the target table, as
# Python floats and numpy copies): measured 464 B/step for one vehicle, 300 + 137 B per
# vehicle for a fleet, the log at 25 Hz included; these bounds are >= 1.4x that.
KINEMATIC_STEP_BYTES = 256
KINEMATIC_VEHICLE_BYTES = 128
BASE_BYTES = 256 * 2**20  # interpreter, numpy, MuJoCo model and kernels: not per step
# The share of the available memory a run may plan to use (the OS and other work keep the rest).
MEMORY_FRACTION = 0.8


@dataclass(frozen=True)
class Footprint:
    """A run's estimated size: ``memory`` peak and ``disk`` (``log.npz`` and the rest) [bytes].

    ``log_samples`` x ``log_columns`` is the log; ``steps`` the kinematic model's full-rate
    record (0 for 6-DOF).
    """

    memory: int
    disk: int
    log_samples: int
    log_columns: int
    steps: int


def kinematic_step_bytes(vehicles: int) -> int:
    """Upper bound of the kinematic record's memory per step [bytes] for ``vehicles``."""
    return KINEMATIC_STEP_BYTES + KINEMATIC_VEHICLE_BYTES * max(1, vehicles)


def _series_width() -> int:
    return sum(math.prod(shape) for shape in SERIES.values())


def footprint(s: Scenario) -> Footprint:
    """Estimate ``s``'s memory and disk needs before building anything (cheap: arithmetic)."""
    v = s.vehicles.count
    columns = _series_width() + FLEET_COLUMNS * v
    extra = 0
    steps = 0
    if s.model == "kinematic":
        steps = int(round(s.duration / s.kinematic.dt)) + 1
        every = max(1, int(round(1.0 / (s.output.log_hz * s.kinematic.dt))))
        samples = -(-steps // every)
        extra = steps * kinematic_step_bytes(v)
        events = 0
    else:
        samples = math.ceil(s.duration * s.output.log_hz) + 2
        blocks = BLOCK_COLUMNS
        if s.navigation.source == "estimate":
            blocks += NAV_COLUMNS
        if s.ekf.log_covariance:
            blocks += EKF_COV_COLUMNS
        if s.rotors.thrust_map == "esc":
            blocks += POWER_COLUMNS
        # Vehicle 0's own columns, and in a fleet every vehicle's again, stacked.
        columns += blocks + ((blocks + STACKED_SERIES_COLUMNS) * v if v > 1 else 0)
        if v > 1 and s.wind.varies:
            columns += FLEET_WIND_COLUMNS * v  # the wind field's fleet_wind
        events = math.ceil(s.duration * s.camera.rate_hz) + 2
        if s.wind.varies:
            extra = (math.ceil(s.duration * s.wind.update_hz) + 2) * WIND_SAMPLE_BYTES
    event_cols = sum(math.prod(e) for e in EVENTS.values())
    event_cols += FLEET_EVENT_COLUMNS * (v - 1)  # the further vehicles' detections
    log_bytes = (samples * columns + events * event_cols) * FLOAT
    return Footprint(
        memory=BASE_BYTES + LOG_COPIES * log_bytes + extra,
        disk=log_bytes + 2**20,  # log.npz at most uncompressed, + scenario.toml, metrics.json
        log_samples=samples,
        log_columns=columns,
        steps=steps,
    )


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def available_memory() -> int | None:
    """Memory a new allocation can have now [bytes]: Linux's MemAvailable (free plus
    reclaimable cache), else free pages, else half the physical memory; None if unknown."""
    avail = _meminfo_available()
    if avail is not None:
        return avail
    try:
        page = os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
    for name, share in (("SC_AVPHYS_PAGES", 1.0), ("SC_PHYS_PAGES", 0.5)):
        try:
            pages = os.sysconf(name)
        except (ValueError, OSError):
            continue
        if pages > 0:
            return int(pages * page * share)
    return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short decimal figure: ``512 B``, ``3.4 MB``, ``37 TB``."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1000
    raise AssertionError("unreachable")  # pragma: no cover
