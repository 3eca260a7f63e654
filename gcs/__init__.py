"""UltraSwarm ground control station: a fleet library, the `ultraswarm gcs` CLI, mission and
parameter files, and telemetry logging (tlog and rerun).

The GCS speaks MAVLink only; it never imports the autopilot or the simulator.

    from gcs.fleet import Fleet
    with Fleet(["udpin:0.0.0.0:14550"]) as fleet:
        fleet.wait_for_vehicles(3, timeout_s=10)
        results = fleet.arm("all")
"""
