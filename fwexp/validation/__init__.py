"""Checks of the flight models against independent references (see docs/X8_MODEL.md)."""
