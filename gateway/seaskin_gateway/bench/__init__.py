"""The gateway's benchmarks (``seaskin-gateway bench``): offline replay and live latency."""
