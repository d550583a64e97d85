"""The terminal view: the dashboard's numbers as rich tables, one per vehicle; no I/O."""

from __future__ import annotations

from collections.abc import Sequence

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

from .view import STALE, VehicleView

SEVERE = frozenset({"overload", "slip", "saturated", "sensor_fault", STALE,
                    "depth_sensor_fault"})


def _f(x: float | None, digits: int) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _alarms(alarms: Sequence[str]) -> Text:
    if not alarms:
        return Text("none", style="green")
    severe = any(a in SEVERE for a in alarms)
    return Text(", ".join(alarms), style="bold white on red" if severe else "bold yellow")


_GRASP_STYLE = {"holding": "bold green", "slipping": "bold white on red",
                "dropped": "bold white on red", "contact": "blue", "released": "dim"}


def _grasp(state: str) -> Text:
    return Text(state or "–", style=_GRASP_STYLE.get(state, ""))


def _margin(m: float | None) -> Text:
    """The grip margin as a number and a 10-cell bar (red below 0.2, amber below 0.5)."""
    if m is None:
        return Text("–")
    cells = round(max(0.0, min(1.0, m)) * 10)
    style = "red" if m < 0.2 else "yellow" if m < 0.5 else "green"
    return Text(f"{m:.2f} ") + Text("█" * cells + "·" * (10 - cells), style=style)


def _uptime(s: float | None) -> str:
    if s is None:
        return "–"
    h, rem = divmod(int(s), 3600)
    return f"{h}:{rem // 60:02d}:{rem % 60:02d}"


def vehicle_title(v: VehicleView) -> str:
    return (f"[b]{v.vehicle}[/b]  depth {_f(v.depth_m, 2)} m · {_f(v.pressure_kpa, 1)} kPa · "
            f"water {_f(v.temperature_c, 1)} °C · rate {_f(v.rate_hz, 0)} Hz · "
            f"dropped {'–' if v.dropped is None else v.dropped} · "
            f"latency {_f(v.latency_ms, 2)} ms · model {v.model or '–'} · "
            f"up {_uptime(v.uptime_s)}")


def vehicle_table(v: VehicleView) -> Group:
    """The vehicle's line (depth, health) above a table of its fingers."""
    t = Table(expand=False)
    t.add_column("finger")
    for name in ("fx N", "fy N", "fz N"):
        t.add_column(name, justify="right")
    t.add_column("τz N·m", justify="right")
    t.add_column("contact")
    t.add_column("grasp")
    t.add_column("margin", justify="right")
    t.add_column("alarms")
    t.add_column("age s", justify="right")
    for f in v.fingers:
        t.add_row(f.finger, _f(f.fx, 2), _f(f.fy, 2), _f(f.fz, 2), _f(f.tz, 4),
                  Text("contact", style="bold blue") if f.contact else Text("free"),
                  _grasp(f.grasp), _margin(f.margin), _alarms(f.alarms), _f(f.age_s, 1))
    if v.alarms:
        t.caption = f"vehicle alarms: {', '.join(v.alarms)}"
    return Group(Text.from_markup(vehicle_title(v)), t)


def render(views: Sequence[VehicleView], header: str = "") -> RenderableType:
    parts: list[RenderableType] = [Text(header, style="dim")] if header else []
    if not views:
        parts.append(Text("waiting for a gateway on Zenoh (seaskin/**)…", style="dim"))
    parts.extend(vehicle_table(v) for v in views)
    return Group(*parts)
