"""A scene models only what it contains: structure-only scenes never load the fluid solver."""
import subprocess
import sys


def test_structure_only_scene_does_not_import_fluid():
    code = ("import sys, mpsfsi; from mpsfsi.case import run_case; run_case('plate-static', progress=False);"
            "print(any(m.startswith(('mpsfsi.fluid.solver', 'numba')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"
