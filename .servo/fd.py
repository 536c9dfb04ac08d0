import numpy as np, sys
sys.path.insert(0, "tests")
from conftest import central
from stridemap import ReturnMap, get_model
from stridemap.robot.controller import BoundingController
G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5]) + float(sys.argv[1]) * np.array([0, 0, 1, -1, 0, 0, 0, 0])
U = np.array([*G, 15.0, 15.0, np.radians(-15.0), np.radians(-15.0)])
c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
model = get_model("scout2_replica")
P = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
s = P.evaluate(X, U)
print(s.sequence, s.flows["limited_time"])
A, B = central(P, X, U)
np.set_printoptions(precision=3, linewidth=200)
print("A err", np.abs(s.A - A).max() / np.abs(A).max(), "B err", np.abs(s.B - B).max() / np.abs(B).max())
print(np.abs(s.A - A) / np.abs(A).max())
print(np.abs(s.B - B) / np.abs(B).max())
