"""``python -m auv_sim.replay``: replay a bag onto live topics (:mod:`auv_sim.ros.replay`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.replay")
