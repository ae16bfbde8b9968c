"""The 1 kHz SOIE impedance controller in your own loop, here against a simulated Hi5.

Replace ``SimDevice`` by your device's read/write (or ``soie.device.open_device_url``
with ``udp://HOST:PORT``) and call ``update`` once per control period with the measured
period. Run: python examples/controller_on_a_device.py
"""

import math

import numpy as np

from soie import impedance_map
from soie.control import ControllerKind, GainSchedule, ImpedanceController
from soie.sim.hi5 import SimDevice

# The gain schedule: the paper's 8 x 8 SOIE map, looked up by the current noise condition.
schedule = GainSchedule(impedance_map(np.arange(8.0), np.arange(8.0)), ControllerKind.SOIE)
controller = ImpedanceController(schedule, own_bias_deg=3.0, partner_bias_deg=1.0)
device = SimDevice(own_bias_deg=3.0)

period_s = 0.001  # in a real loop: the measured time since the previous cycle
torques = []
for cycle in range(2000):  # 2 s of simulated time
    sensors = device.read()
    torque = controller.update(cycle * period_s, 0.0 if cycle == 0 else period_s, sensors)
    device.write(torque)
    torques.append(sensors.interaction_torque_Nm)

k = controller.gains.lambda_ * 180 / math.pi
print(f"stiffness {k:.2f} Nm/rad; last motor torque {torque:+.3f} Nm")
print(f"watchdog trips {controller.watchdog.trips}")
print(f"decoded target (eta~ + tau/L) {math.degrees(controller.decoded_target_rad):+.3f} deg")
rms = float(np.sqrt(np.mean(np.square(torques[1000:]))))
print(f"RMS interaction torque over the last second: {rms:.4f} Nm")
