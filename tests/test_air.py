"""Per-vehicle air (world/air.py, world/wind.py): the fluid model's replica equals MuJoCo's,
each fleet vehicle's drag and rotors take its own wind, and a fleet in the Dryden field
feels turbulence correlated by separation."""

import mujoco
import numpy as np
import pytest

from standoff_mj.sim.build import build_rollout, run
from standoff_mj.world.air import FleetAir, body_fluid_qfrc, fluid_geoms
from standoff_mj.world.fleet import compose_fleet, fleet_simulations
from standoff_mj.world.physics import load_model
from standoff_mj.world.rotors import RotorSpeedModel
from standoff_mj.world.scenes import world_path
from standoff_mj.world.wind import WindField, WindParams

# Every term of the ellipsoid model on (blunt, slender, angular, Kutta, Magnus; added mass
# from the shape), off-centre and rotated geoms, a capsule's semi-axes.
_ALL_TERMS = """<mujoco><option density="1.225" viscosity="1.8e-5"/><worldbody>
<body name="b" pos="0 0 5"><freejoint/>
<inertial pos="0.01 0.02 -0.03" mass="2" diaginertia="0.02 0.03 0.04"/>
<geom type="ellipsoid" size="0.3 0.1 0.05" pos="0.05 0 0.02" euler="0.1 0.2 0.3" density="0"
      fluidshape="ellipsoid" fluidcoef="0.6 0.3 1.2 1.0 0.8"/>
<geom type="capsule" size="0.05 0.2" pos="-0.1 0 0" density="0" fluidshape="ellipsoid"/>
</body></worldbody></mujoco>"""


@pytest.mark.parametrize("which", ["all_terms", "force_lag", "speed"])
def test_the_fluid_replica_is_mujocos(which):
    if which == "all_terms":
        m = mujoco.MjModel.from_xml_string(_ALL_TERMS)
    else:
        m = load_model(world_path("default", which))
    d = mujoco.MjData(m)
    b = 1
    rng = np.random.default_rng(0)
    jnt = int(m.body_jntadr[b])
    qa, va = int(m.jnt_qposadr[jnt]), int(m.jnt_dofadr[jnt])
    for _ in range(6):
        q = rng.standard_normal(4)
        d.qpos[qa + 3 : qa + 7] = q / np.linalg.norm(q)
        d.qvel[va : va + 6] = rng.standard_normal(6) * (10, 10, 5, 3, 3, 3)
        wind = rng.standard_normal(3) * 5.0
        m.opt.wind[:] = wind
        mujoco.mj_forward(m, d)
        got = body_fluid_qfrc(m, d, b, fluid_geoms(m, b), wind, np.zeros(m.nv))
        ref = d.qfrc_fluid[va : va + 6]
        # The same arithmetic in another order: a few ulps of the largest term.
        np.testing.assert_allclose(got[va : va + 6], ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_the_fluid_kernel_compiled_equals_interpreted():
    # Plain floats: the same bits compiled and interpreted, on random velocities, shapes and
    # every coefficient on (and at rest: the 1/speed and 1/projection guards).
    from standoff_mj.world.air import compiled, ellipsoid_fluid_local

    fn = compiled().ellipsoid_fluid_local
    rng = np.random.default_rng(5)
    a, b = np.zeros(6), np.zeros(6)
    for i in range(500):
        lv = rng.standard_normal(6) * (3, 3, 3, 10, 10, 10) * (i % 50 != 0)
        size = rng.uniform(0.02, 0.5, 3)
        fl = np.concatenate([[1.0], rng.uniform(0.0, 1.5, 5), rng.uniform(0, 0.01, 6)])
        ellipsoid_fluid_local(lv, 1.225, 1.8e-5, size, fl, a)
        fn(lv, 1.225, 1.8e-5, size, fl, b)
        assert np.array_equal(a, b), (i, a, b)


def test_a_body_without_ellipsoid_geoms_is_refused():
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="box"><freejoint/><geom size="0.1" mass="1"/>'
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="'box' has no fluidshape='ellipsoid'"):
        fluid_geoms(m, 1)


@pytest.mark.parametrize("rotor_model", ["force_lag", "speed"])
def test_each_fleet_vehicle_has_its_own_drag_and_rotor_wind(rotor_model):
    # Three vehicles at 40, 100 and 160 m in a sheared, turbulent wind (the field): each one's
    # fluid force (MuJoCo's at option/wind + FleetAir's held difference) is the fluid model
    # at its own wind, exactly at the update; its rotor block reads that wind.
    sims = fleet_simulations(3, None) if rotor_model == "force_lag" else None
    if sims is None:
        from standoff_mj.world.physics import Simulation

        sims = fleet_simulations(3, Simulation(compose_fleet(3, rotor_model="speed")))
    m, d = sims[0].model, sims[0].data
    sims[0].reset_world()
    rng = np.random.default_rng(1)
    for k, s in enumerate(sims):
        s.place((100.0 * k, -50.0 * k, 40.0 + 60.0 * k), 0.3 * k, tuple(rng.standard_normal(3) * 8))
    mujoco.mj_forward(m, d)
    p = WindParams(velocity=(6.0, 2.0, 0.0), turbulence="light", turbulence_model="field",
                   shear="log")  # fmt: skip
    air = FleetAir(sims, p.update_hz)
    wf = WindField(p, sims[0], 10.0, np.random.default_rng(2), sims, air)
    rotors = (
        [RotorSpeedModel(s, 250.0, wind_w=air.wind_w[i]) for i, s in enumerate(sims)]
        if rotor_model == "speed"
        else []
    )
    wf.update(3.0)
    air.update(3.0)
    winds = np.array(wf.vehicle_wind)
    assert np.all(np.ptp(winds, axis=0)[:2] > 0.1), winds  # shear and turbulence differ
    mujoco.mj_forward(m, d)
    for i, s in enumerate(sims):
        # option/wind + (w_i - option/wind): an ulp of a ~10 m/s wind.
        np.testing.assert_allclose(air.wind_w[i], winds[i], rtol=0, atol=1e-14)
        dofs = slice(s._vadr, s._vadr + 6)
        total = d.qfrc_fluid[dofs] + d.qfrc_applied[dofs]
        own = body_fluid_qfrc(m, d, s.body_id, fluid_geoms(m, s.body_id), winds[i],
                              np.zeros(m.nv))[dofs]  # fmt: skip
        # A difference of two fluid forces added to a third: ulps of the drag (~5 N).
        np.testing.assert_allclose(total, own, rtol=0, atol=1e-12)
        if rotors:
            assert rotors[i]._wind is air.wind_w[i]
    assert not d.qfrc_applied[sims[0]._vadr : sims[0]._vadr + 6].any()  # vehicle 0: MuJoCo's


def test_a_fleet_in_the_field_feels_its_own_turbulence():
    # coop-2d-moving in light turbulence over a 3 m/s wind, 3 vehicles 80-300 m apart:
    # every vehicle's logged wind is its own (the controllers' ideal wind estimate with it),
    # the same seed gives the same winds, and the series model gives all the same one.
    sets = ["duration=40", 'wind.turbulence="light"', "wind.velocity=[3.0, 0.0, 0.0]",
            'wind_observer.source="truth"']  # fmt: skip
    from standoff_mj.config import scenario as sc

    field = sc.apply_overrides(sc.load("coop-2d-moving"), [*sets, 'wind.turbulence_model="field"'])
    ro = build_rollout(field)
    a = ro.run().log.arrays
    b = run(field).log.arrays
    assert np.array_equal(a["fleet_wind"], b["fleet_wind"])
    fw = a["fleet_wind"]
    np.testing.assert_array_equal(fw[:, 0], a["wind"])
    assert np.abs(fw[:, 1] - fw[:, 0]).max() > 0.3 and np.abs(fw[:, 2] - fw[:, 0]).max() > 0.3
    series = sc.apply_overrides(sc.load("coop-2d-moving"), sets)
    fs = run(series).log.arrays["fleet_wind"]
    assert np.array_equal(fs[:, 1], fs[:, 0]) and np.array_equal(fs[:, 2], fs[:, 0])
    # Each controller's ideal wind estimate is its own vehicle's wind (the first run's).
    wf = next(w for w in ro.world if isinstance(w, WindField))
    for k, ch in enumerate(ro.chains):
        assert ch.controller.velocity.wind_estimate_w == wf.vehicle_wind[k]
    assert len({tuple(w) for w in wf.vehicle_wind}) == 3
    assert isinstance(ro.world[-1], FleetAir)
