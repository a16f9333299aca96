"""The application layer (docs/design.md §1): the lab bench (a camera on a rig), the two-view
session, the demo and the command line. It stands above capture, calib, pipeline and the rig,
and below the service; nothing beneath it imports it."""
