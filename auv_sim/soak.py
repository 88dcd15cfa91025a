"""``python -m auv_sim.soak``: the crash restart N times (:mod:`auv_sim.ros.soak`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.soak")
