"""Flight-control cascade, one loop per module: velocity -> attitude -> rate -> mixer."""

from standoff_mj.control.attitude import AttitudeController
from standoff_mj.control.cascade import Cascade, ControlParams
from standoff_mj.control.gains import AttitudeGains, RateGains
from standoff_mj.control.mixer import Mixer
from standoff_mj.control.rate import RateController
from standoff_mj.control.setpoints import AttitudeSetpoint, RateSetpoint, TorqueSetpoint
from standoff_mj.control.velocity import VelocityController, VelocityGains
from standoff_mj.signals import VehicleConstants, VehicleState, VelocitySetpoint

__all__ = [
    "AttitudeController",
    "AttitudeGains",
    "AttitudeSetpoint",
    "Cascade",
    "ControlParams",
    "Mixer",
    "RateController",
    "RateGains",
    "RateSetpoint",
    "TorqueSetpoint",
    "VehicleConstants",
    "VehicleState",
    "VelocityController",
    "VelocityGains",
    "VelocitySetpoint",
]
