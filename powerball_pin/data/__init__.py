"""Embedded data files (the nominal model)."""
