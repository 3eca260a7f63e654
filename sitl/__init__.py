"""The SITL world: JSBSim helicopters, sensor models, simulated mocap and the tracking relay,
lockstep with autopilot processes, scenarios and regression runs."""
