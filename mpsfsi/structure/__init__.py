"""The elastic structure: hexahedral finite elements on scikit-fem.

- :mod:`~mpsfsi.structure.mesh`: Gmsh hexahedral meshes with named facet sets;
- :mod:`~mpsfsi.structure.elasticity`: linear elasticity, K, M, loads and stresses;
- :mod:`~mpsfsi.structure.nonlinear`: total Lagrangian St Venant-Kirchhoff and Newton's method;
- :mod:`~mpsfsi.structure.newmark`: Newmark time integration (Eqs 12-19);
- :mod:`~mpsfsi.structure.solvers`: direct and AMG-CG linear solvers;
- :mod:`~mpsfsi.structure.supports`: boundary conditions as fixed DOFs;
- :mod:`~mpsfsi.structure.body`: the finite element model of one elastic body,
  :class:`~mpsfsi.structure.body.ElasticStructure`.
"""
