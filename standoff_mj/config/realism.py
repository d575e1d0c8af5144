"""The scenario's ``realism`` switch: ``"paper"`` (the default: what the scenario says, the
paper's ideal vehicle and sensors unless it asks otherwise) or ``"real"``: every model of a
real vehicle on, for the keys the scenario does not set itself.

:data:`REAL` is the one declaration: each key, its value under ``realism = "real"`` and why.
A scenario file that names one of these keys keeps its own value; ``--set realism="real"``
on a loaded scenario sets them all (later ``--set`` items win), ``--set realism="paper"``
puts them back to their defaults. docs/rotors-and-air.md, "The realism switch".
"""

from __future__ import annotations

__all__ = ["REAL", "REALISMS"]

REALISMS = ("paper", "real")

# key path -> (value under realism = "real", why)
REAL: dict[str, tuple[object, str]] = {
    "sensors.profile": (
        "realistic",
        "datasheet IMU, GNSS, magnetometer and barometer errors, gimbal pose errors",
    ),
    "navigation.source": ("estimate", "the vehicle flies on its GNSS/INS navigator"),
    "rotors.model": ("speed", "rotor speeds, inflow, rotor drag and their lags"),
    "rotors.thrust_map": (
        "esc",
        "PX4's thrust-to-throttle map, ESC, motors and a sagging battery (the actuator chain)",
    ),
    "control.thrust_efficiency.enabled": (
        True,
        "the collective scaled by the thrust efficiency the accelerometer sees (PX4's "
        "hover-thrust estimator's job): the static thrust curve knows no inflow",
    ),
    "control.velocity.descent_rate_max": (
        3.0,
        "below the vortex-ring boundary 0.5 v_h = 3.1 m/s of this vehicle",
    ),
    "wind.turbulence": (
        "light",
        "MIL-HDBK-1797 light Dryden intensities (sigma_u 1.1 m/s at 100 m): 3 sigma on top "
        "of a 15 m/s orbit stays inside the power train's 19 m/s; the mean wind is the "
        "scenario's (MIL-HDBK-1797's own, 7.7 m/s at 20 ft and 12.1 m/s at 100 m on the "
        "log profile, is not)",
    ),
    "ekf.lost_below_fraction": (
        0.1,
        "a track that took under a tenth of its last 50 detections (2 s at 25 Hz) has left its "
        "target and gates out the target's own boxes: declared lost, the next box starts it "
        "again (paper-3d-real without magnetometer errors, seed 0: 123 of 1421 taken in 60 s "
        "and 3.7 km off at 200 s; with it 0.96 m, 4659 of 4736 taken). 0.2 also restarted "
        "good tracks in rejection bursts (the zero-GNSS-error variants)",
    ),
    "wind.turbulence_model": (
        "field",
        "one frozen Dryden field carried by the mean wind, sampled where each vehicle is: "
        "its turbulence passes it at its own airspeed, and a fleet's vehicles feel gusts "
        "correlated by their separation",
    ),
}
