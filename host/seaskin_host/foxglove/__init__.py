"""Foxglove on the top-side: a live Foxglove WebSocket server fed from Zenoh
(:mod:`.live`), the shipped layout (:mod:`.layout`) and the server's benchmark
(:mod:`.bench`). The channels are ``seaskin_gateway.core.channels``'s, the dive log's."""
