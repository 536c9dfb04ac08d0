import numpy as np, sys, pickle, time
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.limitcycle import robot_mass, limit_cycle
from stridemap.robot.config import build
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False)
c = cfg.controller
u = np.asarray(c.inputs(), float)
x = np.array(PR.start)
t = time.time()
lc = limit_cycle(R, c, x, tol=1e-11)
print("time", time.time() - t, flush=True)
print(repr(lc))
z = np.asarray(lc.state, float)
print("state", z.tolist())
s = R.evaluate(z, u)
rho = float(np.abs(np.linalg.eigvals(s.A)).max())
M = robot_mass(R); wg = M * 9.81 * s.x_advance
print("residual", np.abs(s.next - z).max(), "rho", rho, "speed", s.x_advance / s.stride_time, "seq", s.sequence)
print("hip", s.hip_work, "W_el", s.flows["battery_energy"], "eps_mech", s.hip_work / wg, "eps_el", s.flows["battery_energy"] / wg)
print("flows", s.flows)
pickle.dump({"z": z, "s_next": s.next}, open(".servo/cycle_new.pkl", "wb"))
