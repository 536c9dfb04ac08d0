import sys, numpy as np
sys.path.insert(0, "tests/robot"); sys.path.insert(0, "tests")
import test_controlled_massive as T
from stridemap.robot.limitcycle import robot_mass
R, c, x = T.preset_map()
import stridemap.robot.drive as D
# reuse dense_drive but collect the air legs' electrical power: monkeypatch drive to record
rec = []
orig = D.drive
def drive(p, cmds, speeds, reg):
    out = orig(p, cmds, speeds, reg); rec.append(out); return out
D.drive = drive
s, W, Wd, tau_air, lim = T.dense_drive(R, c, x, n_seg=1500)
print("servo", T.dense_drive.servo_energy, "share", T.dense_drive.servo_energy / s.battery_energy, "W_el", s.battery_energy, "quad", W, "tau_air_max", tau_air, "limited_air", lim)
