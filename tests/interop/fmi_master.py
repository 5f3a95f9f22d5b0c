"""A fixed-step co-simulation master in Python with FMPy: railrig's vehicle FMU
(`plant-emulator export-fmu`) and controller FMU (`rig export-fmu`) coupled by name, every
controller output to the vehicle input of the same name and every vehicle output the controller
takes, at the controller's period.

Gauss–Seidel order, as the rig's own loop runs: at each communication point the vehicle's sensor
outputs go to the controller, the controller's command (computed from them: direct feed-through)
goes to the vehicle, then both step. The record of step k is the vehicle's truth after the step
and the command applied during it: what `rig sim` writes per plant tick on `/plant/body`.

    python fmi_master.py VEHICLE.fmu CONTROLLER.fmu --duration 13 [--param NAME=VALUE ...]

prints one CSV row per step.
"""

import argparse
import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

TRUTH = ["body_lateral_accel_mps2", "body_lateral_accel_front_mps2", "body_lateral_accel_rear_mps2",
         "body_yaw_accel_radps2", "body_roll_accel_radps2"]


class Slave:
    """One FMI 3.0 co-simulation FMU: instantiated, its variables by name."""

    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=extract(path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()

    def names(self, causality):
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def vrs(self, names):
        return [self.vars[n].valueReference for n in names]

    def set_parameters(self, params):
        for name, value in params.items():
            v = self.vars[name]
            if v.type == "String":
                self.fmu.setString([v.valueReference], [value])
            elif v.type == "UInt64":
                self.fmu.setUInt64([v.valueReference], [int(value)])
            else:
                self.fmu.setFloat64([v.valueReference], [float(value)])


def run(vehicle_path, controller_path, duration_s, params):
    """Runs the coupled FMUs for `duration_s`; returns the per-step record as a dict of arrays
    (the truth channels, the two commands, the controller's mode)."""
    vehicle, controller = Slave(vehicle_path, "vehicle"), Slave(controller_path, "controller")
    sensors = controller.names("input")
    commands = [n for n in controller.names("output") if n in vehicle.vars and vehicle.vars[n].causality == "input"]
    assert len(sensors) == 8 and len(commands) == 2, (sensors, commands)
    step = float(controller.md.defaultExperiment.stepSize)
    n = int(round(duration_s / step))
    vehicle.fmu.enterInitializationMode(startTime=0.0)
    vehicle.set_parameters(params)
    vehicle.fmu.exitInitializationMode()
    controller.fmu.enterInitializationMode(startTime=0.0)
    controller.fmu.exitInitializationMode()
    v_sensors, v_truth, v_cmd = vehicle.vrs(sensors), vehicle.vrs(TRUTH), vehicle.vrs(commands)
    c_sensors, c_cmd, c_mode = controller.vrs(sensors), controller.vrs(commands), controller.vrs(["mode"])
    truth = np.empty((n, len(TRUTH)))
    applied = np.empty((n, 2))
    mode = np.empty(n, dtype=np.int32)
    for k in range(n):
        t = k * step
        controller.fmu.setFloat64(c_sensors, vehicle.fmu.getFloat64(v_sensors))
        u = controller.fmu.getFloat64(c_cmd)
        mode[k] = controller.fmu.getInt32(c_mode)[0]
        vehicle.fmu.setFloat64(v_cmd, u)
        controller.fmu.doStep(t, step)
        vehicle.fmu.doStep(t, step)
        truth[k] = vehicle.fmu.getFloat64(v_truth)
        applied[k] = u
    for s in (vehicle, controller):
        s.fmu.terminate()
        s.fmu.freeInstance()
    out = {name: truth[:, i] for i, name in enumerate(TRUTH)}
    out.update({commands[0]: applied[:, 0], commands[1]: applied[:, 1], "mode": mode})
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("vehicle")
    p.add_argument("controller")
    p.add_argument("--duration", type=float, default=13.0)
    p.add_argument("--param", action="append", default=[], help="vehicle parameter NAME=VALUE")
    a = p.parse_args()
    params = dict(kv.split("=", 1) for kv in a.param)
    rec = run(a.vehicle, a.controller, a.duration, params)
    names = list(rec)
    print(",".join(names))
    for row in zip(*(rec[n] for n in names)):
        print(",".join(repr(float(x)) if not isinstance(x, np.integer) else str(x) for x in row))


if __name__ == "__main__":
    sys.exit(main())
