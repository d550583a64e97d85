"""I/O edges: everything that leaves the gateway (Zenoh, MAVLink, files) is a Sink."""
