// All-hex box of Lx x Ly x Lz (m) with nx x ny x nz elements, lowest corner (x0, y0, z0).
// Built by extrusion with Layers + Recombine, so every element is a hexahedron.
// Included by plate.geo and gate.geo, which name the faces. Parameters can be set from
// Python (gmsh.parser.setNumber) or from the command line: gmsh -setnumber nx 20 plate.geo
If (!Exists(Lx)) Lx = 0.4; EndIf
If (!Exists(Ly)) Ly = 0.04; EndIf
If (!Exists(Lz)) Lz = 0.4; EndIf
If (!Exists(nx)) nx = 10; EndIf
If (!Exists(ny)) ny = 2; EndIf
If (!Exists(nz)) nz = 10; EndIf
If (!Exists(x0)) x0 = 0; EndIf
If (!Exists(y0)) y0 = -Ly; EndIf
If (!Exists(z0)) z0 = 0; EndIf
If (!Exists(order)) order = 1; EndIf
SetFactory("Built-in");
p = newp;
Point(p) = {x0, y0, z0};
l[] = Extrude {Lx, 0, 0} { Point{p}; Layers{nx}; Recombine; };
s[] = Extrude {0, Ly, 0} { Line{l[1]}; Layers{ny}; Recombine; };
v[] = Extrude {0, 0, Lz} { Surface{s[1]}; Layers{nz}; Recombine; };
eps = 1e-6 * (Lx + Ly + Lz);
Physical Volume("solid") = {v[1]};
xmin[] = Surface In BoundingBox {x0-eps, y0-eps, z0-eps, x0+eps, y0+Ly+eps, z0+Lz+eps};
xmax[] = Surface In BoundingBox {x0+Lx-eps, y0-eps, z0-eps, x0+Lx+eps, y0+Ly+eps, z0+Lz+eps};
ymin[] = Surface In BoundingBox {x0-eps, y0-eps, z0-eps, x0+Lx+eps, y0+eps, z0+Lz+eps};
ymax[] = Surface In BoundingBox {x0-eps, y0+Ly-eps, z0-eps, x0+Lx+eps, y0+Ly+eps, z0+Lz+eps};
zmin[] = Surface In BoundingBox {x0-eps, y0-eps, z0-eps, x0+Lx+eps, y0+Ly+eps, z0+eps};
zmax[] = Surface In BoundingBox {x0-eps, y0-eps, z0+Lz-eps, x0+Lx+eps, y0+Ly+eps, z0+Lz+eps};
Physical Surface("xmin") = {xmin[]};
Physical Surface("xmax") = {xmax[]};
Physical Surface("ymin") = {ymin[]};
Physical Surface("ymax") = {ymax[]};
Physical Surface("zmin") = {zmin[]};
Physical Surface("zmax") = {zmax[]};
Mesh.ElementOrder = order;
Mesh.SecondOrderIncomplete = 0;
