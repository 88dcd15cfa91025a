"""``python -m auv_formation.fleet``: several controllers in one process (:mod:`auv_formation.ros.fleet`)."""

from auv_formation.shim import forward

forward(__name__, "auv_formation.ros.fleet")
