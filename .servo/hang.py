import faulthandler, sys, numpy as np, time
faulthandler.dump_traceback_later(float(sys.argv[3]), exit=True)
from stridemap import get_model
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.config import build
from stridemap.robot.drive import DriveParams
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
d = DriveParams(planetary_efficiency=float(sys.argv[2]), V_nom=float(sys.argv[1]))
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False, drive=d)
u = np.asarray(cfg.controller.inputs(), float); x = np.array(PR.start)
t = time.time(); s = R.evaluate(x, u, jacobian=False); print("nojac", time.time() - t, s.sequence, flush=True)
