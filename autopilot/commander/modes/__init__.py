"""The flight modes, one module each (maneuver.py and sticks.py hold what several share).

What each mode does is its module's docstring; registry.py lists which are flown.
"""
