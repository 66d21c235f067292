"""Reference steps of the KS model as the CommonRoad checker integrates them (for sim's ks tests).

Usage (in the judge's venv): target/commonroad-venv/bin/python tools/commonroad-judge/ks_reference.py

For each case (rear-axle state x, y, steering angle, velocity, orientation; input steering rate,
acceleration; vehicle type 2; dt 0.1 s) prints the state after one step with the checker's
VehicleDynamics.forward_simulation (scipy odeint on vehiclemodels' vehicle_dynamics_ks), or None
when the checker rejects the input (bounds, friction circle).
"""

import numpy as np
from commonroad.common.solution import VehicleType
from commonroad_dc.feasibility.vehicle_dynamics import VehicleDynamics

CASES = [
    ([0.0, 0.0, 0.0, 10.0, 0.0], [0.0, 2.0]),
    ([1.0, 2.0, 0.1, 15.0, 0.5], [0.2, -3.0]),
    ([0.0, 0.0, 1.05, 3.0, -1.0], [0.4, 1.0]),
    ([0.0, 0.0, -0.3, 7.0, 2.0], [-0.4, 8.0]),
    ([0.0, 0.0, 0.0, 7.0, 0.0], [0.0, 11.0]),
    ([5.0, -5.0, 0.02, 30.0, 3.0], [0.05, 6.0]),
    ([0.0, 0.0, 0.0, 0.3, 0.0], [0.1, -11.5]),
    ([0.0, 0.0, 0.0, 50.7, 0.0], [0.0, 4.0]),
    ([0.0, 0.0, -1.0, 2.0, 0.3], [-0.4, 0.0]),
    ([0.0, 0.0, 0.2, 8.0, 1.0], [-0.3, 0.5]),
]

vehicle = VehicleDynamics.KS(VehicleType.BMW_320i)
for x, u in CASES:
    result = vehicle.forward_simulation(np.array(x, dtype=float), np.array(u, dtype=float), 0.1, throw=False)
    print(f"{x} {u} -> {None if result is None else [float(v) for v in result]}")
