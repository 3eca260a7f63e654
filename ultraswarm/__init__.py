"""The `ultraswarm` command: one entry point for every role (see `ultraswarm --help`)."""
