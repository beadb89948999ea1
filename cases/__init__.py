"""The paper's scenes, one leaf module each: ``PRESETS``, ``build_scene``, ``metrics``."""

CASES = {
    "plate-static": "plate_static",
    "plate-vibration": "plate_vibration",
    "hydrostatic-tank": "hydrostatic_tank",
    "dambreak": "dambreak",
    "hydrostatic-plate": "hydrostatic_plate",
    "forced-plate": "forced_plate",
    "cantilever-large": "cantilever_large",
    "dambreak-gate": "dambreak_gate",
    "narrow-gate-asym": "narrow_gate_asym",
    "narrow-gate-sym": "narrow_gate_sym",
}
"""Case name (as on the command line) -> module in this package."""

DEFAULT_CASE = "dambreak-gate"
