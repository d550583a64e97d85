"""The MCU: how samples become CAN frames (per the DBC) and how it answers commands."""
