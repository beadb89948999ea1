"""Fluid-structure coupling (paper Section 3, Eqs 24-27).

- :mod:`~mpsfsi.coupling.interface`: the wetted facets of one elastic body, the
  class :class:`~mpsfsi.coupling.interface.Interface`: the wall and ghost particles
  standing for them and the transfers of displacement, velocity and pressure
  forces between those particles and the finite elements.
"""
