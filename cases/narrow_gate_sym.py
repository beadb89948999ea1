"""Narrow dam break against the elastic gate, case 2 (paper 4.2): the column centred.

The water column of ``dambreak-gate`` narrowed to half the gate's width and centred
(z from W/4 to 3W/4), confined in z by rigid walls up to the gate; the gate and the
tank downstream span the full width. The deflection across the gate stays nearly
uniform: ``tip_ux_ratio_E_A`` near 1.

Outputs as ``dambreak-gate`` in 3D: probes A-E at the free end, the largest
displacement and von Mises stress of the five cross-sections through them
(``section_A_u_max`` ..., Fig 28) and the gate's energies (Fig 29).
"""
from cases.dambreak_gate import PRESETS as _GATE
from cases.dambreak_gate import metrics, plot, scene

__all__ = ["PRESETS", "metrics", "plot", "scene"]

PRESETS = {name: dict(p, layout="sym") for name, p in _GATE.items() if p["dim"] == 3}
"""The 3D presets of ``dambreak-gate`` (``coarse``, ``medium``, ``paper``, ``experiment``)."""
