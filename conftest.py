"""Test-session settings: notebooks (collected with nbmake) run at their quickest size."""
import os

os.environ.setdefault("MPSFSI_QUICK", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
