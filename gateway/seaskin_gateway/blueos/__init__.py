"""BlueOS: the vehicle's Zenoh router and mavlink-server keys, the extension's page."""
