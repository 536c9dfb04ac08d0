import numpy as np, casadi as ca
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.config import build
from stridemap.robot.drive import DriveParams
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
d = DriveParams(planetary_efficiency=1.0, sprocket_efficiency=1.0, V_nom=100.0)
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False, drive=d)
hs = R.hs
u = np.asarray(R._full_inputs(np.asarray(cfg.controller.inputs(), float)))
x = np.array(PR.start)
z0 = hs.initial_vector(x, R._pv, u)
print({n: z0[hs.index[n]] for n in hs.state_names if n[:-1] in ("vlim", "drv", "sweep", "mode")})
Z, P = hs.dae["x"], hs.dae["p"]
st, fld = hs.actuation_field(Z, P)
F = ca.Function("f", [Z, P], [ca.vertcat(*fld.torques), ca.vertcat(*st.flight_torques), ca.vertcat(*fld.terms[4]), hs.dae["ode"]])
p = np.concatenate([u, R._pv])
for o in F(z0, p): print(np.asarray(o).ravel()[:20])
