"""Run a scenario so that every outcome, a failure included, is a :class:`Result`.

:func:`run_guarded` is :func:`standoff_mj.sim.rollout.run` for the command line and the
sweep: an exception inside the loop gives status ``error`` with the log up to the failure,
a Ctrl-C or a signal turned into :class:`~standoff_mj.sim.status.Interrupted` (if
asked) status ``interrupted``, both with the metrics of what was flown; a bad value found
while setting the run up is bad input and raised as :class:`ScenarioError`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

from standoff_mj.app.feasibility import explain_outcome
from standoff_mj.app.text import one_line
from standoff_mj.config.scenario import Scenario, ScenarioError
from standoff_mj.interfaces import Observer
from standoff_mj.offscreen.backend import RenderBackendError
from standoff_mj.sim.log import Log
from standoff_mj.sim.result import Result, empty_log, failed
from standoff_mj.sim.status import interruption_of

__all__ = ["run_guarded"]


def _error_result(
    s: Scenario, log: Log, exc: BaseException, t0: float, catch_interrupt: bool = True
) -> Result:
    # A signal inside a lazy import of a C extension arrives as that ImportError.
    ki = interruption_of(exc)
    if ki is not None:
        if not catch_interrupt:
            raise ki
        exc = ki
    res = failed(s, log, exc, t0)
    if len(log):
        return res
    reason = res.reason + " before the first sample (t = 0)"
    log.meta.update(reason=reason)
    return dataclasses.replace(res, reason=reason)


def run_guarded(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    catch_interrupt: bool = False,
    *,
    observers: Sequence[Observer] = (),
    wrap: dict | None = None,
) -> Result:
    """Run ``scenario``; failures are reported in the Result instead of raised.

    An exception inside the loop gives status ``error`` (reason: the exception) with the
    log up to the failure; with ``catch_interrupt`` a Ctrl-C gives status ``interrupted``.
    A ``ValueError`` while setting the run up is bad input: raised as :class:`ScenarioError`.
    A run that did not converge on an infeasible target speed says so in its reason.
    ``observers`` go to :func:`build_rollout` (live links, pacing; 6-DOF runs only, they
    never change the run); ``wrap`` too (block decorators: the offboard endpoint's).
    """
    # Here, not at import: the rollout pulls in MuJoCo, filterpy and the kernels (~2 s), and
    # the CLI imports this module for every command, --help included.
    from standoff_mj.sim.rollout import build_rollout, run_kinematic

    t0 = time.perf_counter()
    caught: tuple[type[BaseException], ...] = (
        (Exception, KeyboardInterrupt) if catch_interrupt else (Exception,)
    )

    if scenario.model == "kinematic":
        if observers:
            raise ScenarioError("observers need the 6-DOF loop; the kinematic model has none")
        try:
            res = explain_outcome(run_kinematic(scenario))
            return dataclasses.replace(res, wall_time=time.perf_counter() - t0)
        except ScenarioError:
            raise
        except caught as exc:  # the kinematic loop keeps no partial log to save
            log = empty_log(scenario, "kinematic")
            return _error_result(scenario, log, exc, t0, catch_interrupt)
    try:
        ro = build_rollout(scenario, observers=observers, wrap=wrap)
        if catch_interrupt:
            _raise_lost_signal()  # one a lazy import swallowed while the rollout was built
    except ScenarioError:
        raise
    except (ValueError, RenderBackendError) as exc:  # bad input, or no GL for the renderer
        raise ScenarioError(one_line(exc)) from exc
    except caught as exc:
        return _error_result(scenario, empty_log(scenario, "6dof"), exc, t0, catch_interrupt)
    try:
        res = explain_outcome(ro.run(progress))
    except caught as exc:
        return _error_result(scenario, ro.partial_log(), exc, t0, catch_interrupt)
    # One wall time everywhere: the whole run's, the model's build and kernels included.
    return dataclasses.replace(res, wall_time=time.perf_counter() - t0)


def _raise_lost_signal() -> None:
    """Raise the signal the CLI's handler raised and some import swallowed (entry.py), if
    one did: the run stops as interrupted instead of flying on."""
    from standoff_mj.app import entry
    from standoff_mj.sim.status import Interrupted

    if entry._raised is not None:
        raise Interrupted(entry._raised)
