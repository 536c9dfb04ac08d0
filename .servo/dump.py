import sys, pickle, numpy as np
from stridemap import ReturnMap, get_model
from stridemap.core.actuation import StanceTorque
from stridemap.robot.controlled import ControlledMap
from stridemap.robot.presets import SCOUT2
out = {}
def rec(name, s):
    out[name] = [np.array(s.next), np.array(s.A), np.array(s.B)]
for comp in (False, True):
    R = ControlledMap(compiled=comp)
    x = np.array(SCOUT2.start)
    from stridemap.robot.config import build
    c = build({}).controller
    s = R.evaluate(x, np.asarray(c.inputs(), float))
    rec(f"controlled_massless_{comp}", s)
    out[f"controlled_massless_{comp}_flows"] = repr(s.flows) if hasattr(s, "flows") else None
for name in ("scout2", "slip"):
    try:
        m = get_model(name)
    except Exception as e:
        print(name, e); continue
    P = ReturnMap(m, compiled=True)
    x, u = m.example
    rec(f"{name}", P.evaluate(x, u))
P = ReturnMap(get_model("scout2_replica"), actuation=StanceTorque(("back", "front")), compiled=False)
G = np.radians([22.0, 17.0]); X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])
s = P.evaluate(X, [*G, -10.0, -14.0]); rec("stancetorque_replica", s); out["st_hip"] = s.hip_work
P = ReturnMap(get_model("scout2_replica"), compiled=False); rec("replica_template", P.evaluate(X, G))
pickle.dump(out, open(sys.argv[1], "wb"))
print(sorted(out))
