"""Hardware in the loop: device adapters (Components with the Lisa and Forceplate FMUs' ports), their
backends (UDP real-time target, ODrive over CAN, NI-DAQmx), and the device emulators. See docs/HIL.md.

Depends on orchestrator; orchestrator finds the adapters through the ``teleop.adapters`` entry points
and never imports this package. Device SDKs are imported only when their adapter opens.
"""
