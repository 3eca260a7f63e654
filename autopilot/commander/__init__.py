"""The commander: arming, flight modes and failsafe application of one helicopter.

core.py holds what every mode shares (arming and prearm, failsafe application, input freshness,
touchdown and auto-disarm, the commands); mode.py what a mode is (the Mode protocol, its flags,
the context it flies in); modes/ one file per flight mode; registry.py which modes the vehicle
flies; params.py the parameters it reads. Pure core: no sockets, threads, clocks or dialect.
"""

from autopilot.commander.core import Commander
from autopilot.commander.params import COMMANDER_PARAMS

__all__ = ["COMMANDER_PARAMS", "Commander"]
