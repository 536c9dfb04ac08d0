import time, sys, numpy as np, casadi as ca
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.config import build
from stridemap.robot.drive import DriveParams
from stridemap.core.massivemap import erk_integrator
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
d = DriveParams(planetary_efficiency=float(sys.argv[2]), V_nom=float(sys.argv[1]))
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False, drive=d)
hs = R.hs
u = np.asarray(R._full_inputs(np.asarray(cfg.controller.inputs(), float)))
x = np.array(PR.start)
z = hs.initial_vector(x, R._pv, u); p = np.concatenate([u, R._pv])
names = [n for n in hs.state_names if n[:-1] in ("mode", "sweep", "vlim", "drv")] + ["clock", "done", "fault", "W_el"]
dt = float(sys.argv[3])
Z, P = hs.dae["x"], hs.dae["p"]
st, fld = hs.actuation_field(Z, P)
sweep, on_, dr, h, flow = fld.terms
G = ca.Function("g", [Z, P], [ca.vertcat(*st.flight_torques), ca.vertcat(*st.hip_speed), ca.vertcat(*[l.regime_indicator for l in dr.legs]), ca.vertcat(*flow), ca.vertcat(*fld.torques), dr.battery_voltage])
t0 = float(sys.argv[4]) if len(sys.argv) > 4 else 0
if t0:
    F = erk_integrator("dbg0", hs, R.tol, t0, R.max_step); z = np.asarray(F(x0=z, p=p)["xf"]).ravel()
for k in range(40):
    F = erk_integrator("dbg", hs, R.tol, dt, R.max_step)
    t = time.time()
    z = np.asarray(F(x0=z, p=p)["xf"]).ravel()
    print(*[np.round(np.asarray(o).ravel(), 4).tolist() for o in G(z, p)])
    print(f"{t0+(k+1)*dt:.4f} {time.time()-t:.2f}s", {n: round(float(z[hs.index[n]]), 4) for n in names}, flush=True)
    if z[hs.index["done"]]: break
