import numpy as np, sys, pickle
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.limitcycle import robot_mass
from stridemap.robot.config import build
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
p = m.params_type().replace(**{k: v for k, v in cfg.params.items()}) if isinstance(cfg.params, dict) else cfg.params
R = ControlledMap(p, model="scout2_replica", compiled=False)
c = cfg.controller
u = np.asarray(c.inputs(), float)
x = np.array(PR.start)
s = R.evaluate(x, u)
rho = float(np.abs(np.linalg.eigvals(s.A)).max())
M = robot_mass(R)
wg = M * 9.81 * s.x_advance
print("params", R.params)
print("u", u.tolist())
print("residual", np.abs(s.next - x).max(), "rho", rho, "speed", s.x_advance / s.stride_time)
print("seq", s.sequence)
print("hip", s.hip_work, "W_el", s.flows["battery_energy"], "eps_mech", s.hip_work / wg, "eps_el", s.flows["battery_energy"] / wg, "mass", M)
print("flows", s.flows)
pickle.dump({"next": s.next, "A": s.A, "B": s.B, "flows": s.flows}, open(sys.argv[1], "wb"))
