// Elastic gate: thickness Lx (x), length Ly (y, hanging down), width Lz (z).
// Faces: clamped (top, y = y0 + Ly), free (bottom end), wetted (upstream, x = x0),
// dry (downstream, x = x0 + Lx), sides zmin, zmax.
If (!Exists(Lx)) Lx = 0.004; EndIf
If (!Exists(Ly)) Ly = 0.079; EndIf
If (!Exists(Lz)) Lz = 0.1; EndIf
If (!Exists(nx)) nx = 3; EndIf
If (!Exists(ny)) ny = 41; EndIf
If (!Exists(nz)) nz = 16; EndIf
Include "box.geo";
Physical Surface("clamped") = {ymax[]};
Physical Surface("free") = {ymin[]};
Physical Surface("wetted") = {xmin[]};
Physical Surface("dry") = {xmax[]};
