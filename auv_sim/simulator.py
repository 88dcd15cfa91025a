"""``python -m auv_sim.simulator``: the simulator node (:mod:`auv_sim.ros.simulator`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.simulator")
