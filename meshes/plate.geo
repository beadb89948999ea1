// Plate a (x) by b (z), thickness h (y), top face at y = 0 (water side).
// Faces: top, bottom, and the four sides xmin, xmax, zmin, zmax.
// gmsh plate.geo  (GUI)   |   gmsh -3 -setnumber nx 20 -setnumber nz 20 plate.geo
If (!Exists(Ly)) Ly = 0.04; EndIf
If (!Exists(y0)) y0 = -Ly; EndIf
Include "box.geo";
Physical Surface("top") = {ymax[]};
Physical Surface("bottom") = {ymin[]};
Physical Surface("wetted") = {ymax[]};
