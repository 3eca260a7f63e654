"""The automated design method (the paper's section 4): data collection on SITL, identification
of an acceleration model, the batched learned-model simulator, evolution of modular neural
controllers on it, evaluation on JSBSim, and the controller file the autopilot flies.

Nothing on the vehicle imports this package; the vehicle loads what it produces as data
(autopilot/control/neural.py reads controller.json).
"""
