"""``python -m auv_formation.controller``: one vehicle's controller node (:mod:`auv_formation.ros.controller`)."""

from auv_formation.shim import forward

forward(__name__, "auv_formation.ros.controller")
