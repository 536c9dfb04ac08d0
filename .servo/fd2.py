import numpy as np, sys
from stridemap import ReturnMap, get_model
from stridemap.robot.controller import BoundingController
G = np.radians([22.0, 17.0])
X = np.array([0.36, 0.0, G[0], G[1], 1.4, 0.5, -0.5, -0.5])
U = np.array([*G, 15.0, 15.0, np.radians(-15.0), np.radians(-15.0)])
c = BoundingController(touchdown=G, torque=[15.0, 15.0], sweep_limit=np.radians([-15.0, -15.0]))
model = get_model("scout2_replica")
P = ReturnMap(model, model.params_type(), actuation=c, compiled=False)
s = P.evaluate(X, U)
np.set_printoptions(precision=6, linewidth=200)
print("exact", s.A[:, 3])
e = np.eye(8)[3]
for h in (1e-5, 1e-6, 1e-7):
    print(h, (P(X + h * e, U) - P(X - h * e, U)) / (2 * h), (P(X + h * e, U) - P(X, U)) / h)
