import time, numpy as np, cProfile, pstats, sys
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.config import build
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False)
u = np.asarray(cfg.controller.inputs(), float); x = np.array(PR.start)
t = time.time(); s = R.evaluate(x, u, jacobian=False); print("nojac", time.time() - t, s.sequence, s.flows["battery_energy"], np.abs(s.next-x).max(), flush=True)
if len(sys.argv) > 1:
    pr = cProfile.Profile(); pr.enable()
    t = time.time(); s = R.evaluate(x, u); print("jac", time.time() - t, flush=True)
    pr.disable(); pstats.Stats(pr).sort_stats("cumulative").print_stats(25)
