"""Shared fixtures: one compiled model per session (compiling costs ~10 ms, MjData is per test);
scenarios and short runs loaded and run once per session for each argument list."""

import functools

import pytest

from standoff_mj.world.physics import Simulation, load_model, scene_path


@pytest.fixture(scope="session")
def model():
    return load_model()


@pytest.fixture
def sim(model):
    return Simulation(model)


@pytest.fixture(scope="session")
def rmodel():
    """The rotor-speed vehicle's scene (models/scene_rotors.xml)."""
    return load_model(scene_path("speed"))


@pytest.fixture
def rsim(rmodel):
    """A rotor-speed Simulation in hover at 50 m."""
    s = Simulation(rmodel)
    s.reset((0.0, 0.0, 50.0))
    return s


@pytest.fixture
def rotor_kernel_twins():
    """``run(rm, ins, st) -> outputs``: world/rotor_kernel.py's interval_update run
    interpreted and compiled on copies of the same inputs (``ins``: ctrl, act, xmat, qvel,
    wind, dynprm, gainprm, xfrc; ``rm``: the RotorSpeedModel whose constants and rotors
    they use; ``st``: its state), asserting every array equal to the last bit; returns the
    interpreted call's arrays."""
    import numpy as np

    from standoff_mj.world import rotor_kernel as rk

    jit = rk.compiled().interval_update

    def run(rm, ins, st):
        a = [x.copy() for x in ins] + [rm.kernel_constants, rm.kernel_rotors, st.copy()]
        b = [x.copy() for x in ins] + [rm.kernel_constants, rm.kernel_rotors, st.copy()]
        rk.interval_update(*a)
        jit(*b)
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y), (x, y)
        return a

    return run


@pytest.fixture(scope="session")
def scenario():
    """``scenario(name_or_path, *overrides) -> Scenario``: a shipped preset by name (or a TOML
    file by path) with ``key.path=value`` overrides applied (config.scenario's ``load`` and
    ``apply_overrides``), loaded once per session for each argument list. Scenarios are
    frozen dataclasses: tests share them; a variant is a new one (``dataclasses.replace``,
    ``apply_overrides``). Tests of loading itself (bad keys, warnings) load inline."""
    from standoff_mj.config import scenario as sc

    @functools.cache
    def load(name_or_path, *overrides):
        s = sc.load(name_or_path)
        return sc.apply_overrides(s, overrides) if overrides else s

    return load


@pytest.fixture(scope="session")
def short_run(scenario):
    """``short_run(name, *overrides, duration=2.0) -> Result``: the scenario (``scenario``'s
    arguments) with ``duration=`` applied after the overrides (``duration=None``: the
    scenario's own), run by sim.build.run (the 6-DOF or kinematic model it names) once per
    session for each argument list: tests asking for the same run share it (runs are
    deterministic bit for bit). The Result's log arrays are read-only, so a test that would
    change a shared log fails instead of corrupting another's; a test that changes its log,
    or needs its rollout, runs its own."""
    from standoff_mj.sim.build import run

    @functools.cache
    def cached(name, overrides, duration):
        if duration is not None:
            overrides = (*overrides, f"duration={float(duration)!r}")
        res = run(scenario(name, *overrides))
        for a in res.log.arrays.values():
            a.flags.writeable = False
        return res

    def short_run(name, *overrides, duration=2.0):
        return cached(name, overrides, duration)

    return short_run
