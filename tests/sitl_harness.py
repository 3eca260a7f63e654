"""SITL process trees for the SITL and interop tests (the launcher `ultraswarm regress` uses)."""

from ultraswarm.sitl_process import SitlProcess, free_udp_port, running_sitl

__all__ = ["SitlProcess", "free_udp_port", "running_sitl"]
