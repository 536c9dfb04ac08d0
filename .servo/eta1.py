import numpy as np, sys, pickle
from stridemap import get_model
import stridemap; print(stridemap.__file__)
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2_REPLICA as PR
from stridemap.robot.config import build
from stridemap.robot.drive import DriveParams
m = get_model("scout2_replica")
cfg = build({}, preset=PR, params_type=m.params_type, nstate=8)
d = DriveParams(planetary_efficiency=float(sys.argv[3]), sprocket_efficiency=1.0, V_nom=float(sys.argv[2]))
R = ControlledMap(m.params_type().replace(**cfg.params), model="scout2_replica", compiled=False, drive=d)
u = np.asarray(cfg.controller.inputs(), float)
x = np.array(PR.start)
s = R.evaluate(x, u, jacobian=False)
print(s.event_times, s.sequence, s.next.tolist(), s.hip_work, s.flows["battery_energy"], s.flows["limited_time"])
pickle.dump(s.next, open(sys.argv[1], "wb"))
