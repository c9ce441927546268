"""Finite elements (plain numpy)."""
