"""Input and output of runs.

- :mod:`~mpsfsi.io.checkpoint`: checkpoints of the whole dynamic state, written atomically;
- :mod:`~mpsfsi.io.summary`: the files every run writes, ``summary.json`` and ``probes.csv``;
- :mod:`~mpsfsi.io.vtk`: ParaView output (VTU frames indexed by a PVD collection), the
  class :class:`~mpsfsi.io.vtk.SeriesWriter`;
- :mod:`~mpsfsi.io.run_folder`: a finished run read back from its folder, the
  class :class:`~mpsfsi.io.run_folder.RunFolder`.
"""
