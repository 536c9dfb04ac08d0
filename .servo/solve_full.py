import numpy as np, sys, time
sys.path.insert(0, "tests/robot")
from test_replica_cycle import FULL_CYCLE, FULL_INPUTS, scaled_params
from stridemap import ReturnMap, get_model
from stridemap.robot.config import build
model = get_model("scout2_replica")
c = build({}).controller.with_inputs(FULL_INPUTS)
P = ReturnMap(model, scaled_params(model, 1.0), actuation=c, compiled=False)
x = FULL_CYCLE.copy()
for k in range(8):
    s = P.evaluate(x, FULL_INPUTS)
    r = s.next - x
    print(k, np.abs(r).max(), s.sequence, flush=True)
    if np.abs(r).max() < 1e-11:
        break
    x = x - np.linalg.solve(s.A - np.eye(8), r)
print("state", x.tolist())
rho = np.abs(np.linalg.eigvals(s.A)).max()
t_cut = s.event_times["stop_back"] - (s.event_times["touchdown_back"] + s.sweep_time[0])
print("rho", rho, "t_cut", t_cut, "seq", s.sequence, flush=True)
