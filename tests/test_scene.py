"""Scene validation and TOML loading: every bad input gives one ValueError naming it."""
import pytest

from mpsfsi.scene import BoxMesh, ElasticBody, Material, Scene, load_scene, scene_from_dict

ALU = Material(2700.0, 67.5e9, 0.34)
MESH = BoxMesh((0.4, 0.04, 0.4), (4, 1, 4), (0.0, -0.04, 0.0))


def body(**kw):
    return ElasticBody(**{"name": "plate", "mesh": MESH, "material": ALU, "clamped": ("xmin",), **kw})


@pytest.mark.parametrize("kwargs, match", [
    (dict(E=0.0), "material.E = 0.0"),
    (dict(E=-1e9), "material.E"),
    (dict(rho=0.0), "material.rho"),
    (dict(nu=0.5), "material.nu = 0.5"),
    (dict(nu=-1.0), "material.nu"),
])
def test_bad_material(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Material(**{"rho": 2700.0, "E": 67.5e9, "nu": 0.34, **kwargs})


@pytest.mark.parametrize("kwargs, match", [
    (dict(element="Hex3"), "element = 'Hex3'"),
    (dict(element="hex2"), "did you mean 'Hex2'"),
    (dict(rayleigh=(-1.0, 0.0)), "rayleigh"),
    (dict(support_model="edges"), "support_model"),
    (dict(clamped=()), "clamped"),
    (dict(tol=0.0), "tol"),
])
def test_bad_body(kwargs, match):
    with pytest.raises(ValueError, match=match):
        body(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(dt=0.0, t_end=1.0), "scene.dt = 0.0"),
    (dict(dt=-1e-3, t_end=1.0), "scene.dt"),
    (dict(dt=1e-3, t_end=0.0), "scene.t_end"),
    (dict(bodies=()), "nothing to simulate"),
])
def test_bad_scene(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scene(**{"bodies": (body(),), **kwargs})


def test_bad_mesh_spec():
    with pytest.raises(ValueError, match=r"mesh.size\[1\]"):
        BoxMesh((0.4, -0.04, 0.4), (4, 1, 4))
    with pytest.raises(ValueError, match="mesh.cells"):
        BoxMesh((0.4, 0.04, 0.4), (4, 0, 4))


def test_unknown_facet_name():
    from mpsfsi.structure.body import ElasticStructure
    with pytest.raises(ValueError, match="facet group.*xmn.*do not exist"):
        ElasticStructure(body(clamped=("xmn",)))


TOML = """
analysis = "static"
[[bodies]]
name = "plate"
element = "HexS2"
simply_supported = ["xmin", "xmax", "zmin", "zmax"]
pressure = { top = 5886.0 }
[bodies.material]
rho = 2700.0
E = 67.5e9
nu = 0.34
[bodies.mesh]
size = [0.4, 0.04, 0.4]
cells = [4, 1, 4]
origin = [0.0, -0.04, 0.0]
"""


def test_toml_round_trip(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(TOML)
    s = load_scene(path)
    assert s.bodies[0].material == ALU
    assert s.bodies[0].mesh == BoxMesh((0.4, 0.04, 0.4), (4, 1, 4), (0.0, -0.04, 0.0))
    assert s.bodies[0].pressure == (("top", 5886.0),)
    assert s.analysis == "static"


@pytest.mark.parametrize("text, match", [
    (TOML.replace('element = "HexS2"', 'elemnt = "HexS2"'), "unknown key 'elemnt'; did you mean 'element'"),
    (TOML.replace("rho = 2700.0", ""), "missing required key 'rho'"),
    (TOML.replace("E = 67.5e9", 'E = "stiff"'), "material.E = 'stiff': must be a number"),
    (TOML.replace('analysis = "static"', "analysis = static"), "TOML syntax error"),
    (TOML.replace("cells = [4, 1, 4]", "cells = [4, 1.5, 4]"), "mesh.cells"),
])
def test_toml_errors(tmp_path, text, match):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_scene(path)


def test_missing_scene_file():
    with pytest.raises(ValueError, match="does not exist"):
        load_scene("nope.toml")


def test_scene_from_dict_unknown_top_level_key():
    with pytest.raises(ValueError, match="unknown key 'bodys'; did you mean 'bodies'"):
        scene_from_dict({"bodys": []})


def _every_preset():
    import cases
    from mpsfsi.case import load_case

    return [(name, preset) for name in cases.CASES for preset in load_case(name).PRESETS]


@pytest.mark.parametrize("name, preset", _every_preset())
def test_every_preset_of_every_case_is_a_valid_scene(name, preset):
    """Scene validation runs on construction: a preset that cannot be seeded (a tank that is
    not a whole number of l0, a block outside its tank, ...) fails here, not hours into a
    user's run."""
    from mpsfsi import build_scene

    scene = build_scene(name, preset)
    assert scene.bodies or scene.fluid is not None
    assert scene.analysis == "static" or scene.t_end > 0
