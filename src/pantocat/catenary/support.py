"""Supports: steady arm (contact wire) and messenger support, springs + masses to ground.

At every support x = i * span the contact wire is held by the steady arm (vertical
stiffness k_SA, mass m_SA lumped at the node) and the messenger by its support
(bracket, stiffness k_MS, mass m_MS).  Their static forces are pre-forces found by
the form-finding; dynamically they act as linear springs about the static state.
"""

from __future__ import annotations

from dataclasses import dataclass

from .description import CatenaryDescription


@dataclass(frozen=True)
class Support:
    stiffness: float  # N/m (0 = none)
    mass: float  # kg lumped at the wire node


def supports_of(desc: CatenaryDescription, n_wires: int) -> list[Support]:
    """Support spring/mass per wire index (0 = contact wire, 1 = messenger)."""
    s = desc.supports
    out = [Support(s.steady_arm_stiffness, s.steady_arm_mass)]
    if n_wires > 1:
        out.append(Support(s.messenger_support_stiffness, s.messenger_support_mass))
    return out
