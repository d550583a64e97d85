"""The seaskin MAVLink dialect (``seaskin.xml``: common.xml + GRIP_WRENCH) and its codec."""
