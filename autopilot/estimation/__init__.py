"""The autopilot's flying estimator (pure core): an unscented Kalman filter over position,
velocity, attitude and IMU biases with mocap, magnetometer and sonar updates.

    from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
"""

from autopilot.estimation.navigation_filter import ESTIMATION_PARAMS, NavigationFilter

__all__ = ["ESTIMATION_PARAMS", "NavigationFilter"]
