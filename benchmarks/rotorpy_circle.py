"""RotorPy reference flight for the benchmark: SE3 control on a 60 s, 5 m circle at 100 Hz.

Run by benchmarks/__main__.py in a subprocess with an interpreter that has RotorPy;
prints the real-time factor."""

import time

import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.environments import Environment
from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
from rotorpy.vehicles.crazyflie_params import quad_params
from rotorpy.vehicles.multirotor import Multirotor

traj = ThreeDCircularTraj(
    center=np.array([0, 0, 0]), radius=np.array([5, 5, 0]), freq=np.array([0.1, 0.1, 0])
)
env = Environment(
    vehicle=Multirotor(quad_params),
    controller=SE3Control(quad_params),
    trajectory=traj,
    sim_rate=100,
)
t = time.perf_counter()
env.run(t_final=60, use_mocap=False, plot=False, animate_bool=False, verbose=False)
print(60.0 / (time.perf_counter() - t))
