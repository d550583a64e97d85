"""The top-side: what operators on the surface watch (dashboard, terminal view, demo).

``hub`` is pure (Zenoh samples in, display messages out); ``bridge`` attaches it to a
Zenoh session; ``server`` serves the dashboard; ``terminal`` renders the terminal view;
``supervisor`` runs the demo's processes.
"""
