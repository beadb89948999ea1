"""Bad scenes that only a whole scene can reveal: units, overlaps, sealing, CFL."""
import pytest

from mpsfsi import build_scene, simulate
from mpsfsi.fluid.params import MPSParams
from mpsfsi.scene import (BoxMesh, ElasticBody, Fluid, FluidBlock, FrontProbe, HeightProbe, Material, PressureProbe,
                          Scene, Tank, Wall)

ALU = dict(rho=2700.0, E=67.5e9, nu=0.34)


@pytest.mark.parametrize("kwargs, match", [
    (dict(ALU, rho=2.7), r"material.rho = 2.7: .*kg/m3"),
    (dict(ALU, E=67.5), r"material.E = 67.5: .*in Pa"),
])
def test_material_in_wrong_units(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Material(**kwargs)


def water(l0=0.02, rho=1000.0, block=((0.0, 0.0, 0.0), (0.4, 0.6, 0.4)), tank=((0.0, 0.0, 0.0), (0.4, 0.8, 0.4))):
    return Fluid(MPSParams(l0=l0, dim=3, rho=rho), (FluidBlock(*block),), Tank(*tank))


def test_water_density_in_wrong_units():
    with pytest.raises(ValueError, match=r"fluid.params.rho = 1.0: .*water: 1000"):
        water(rho=1.0)


def test_fluid_outside_the_tank():
    with pytest.raises(ValueError, match=r"fluid.blocks\[0\].*not inside the tank"):
        water(block=((0.0, 0.0, 0.0), (0.6, 0.6, 0.4)))


@pytest.mark.parametrize("field, value", [("settle", -0.1), ("settle", float("inf")), ("settle_damping", 0.0),
                                          ("headroom", 0.0), ("headroom", float("nan"))])
def test_bad_settling(field, value):
    with pytest.raises(ValueError, match=rf"fluid.{field} = {value}"):
        Fluid(MPSParams(l0=0.02, dim=3), (FluidBlock((0.0, 0.0, 0.0), (0.4, 0.6, 0.4)),),
              Tank((0.0, 0.0, 0.0), (0.4, 0.8, 0.4)), **{field: value})


def test_tank_not_a_whole_number_of_l0():
    # the dam-break tank 4L x 3L at l0 = L / 14.6 (a preset that once failed only when seeded)
    with pytest.raises(ValueError, match=r"fluid.tank.hi = .*must be a whole number of l0 = 0.01"):
        water(l0=0.01, block=((0.0, 0.0, 0.0), (0.146, 0.292, 0.07)), tank=((0.0, 0.0, 0.0), (0.584, 0.438, 0.07)))


def test_l0_larger_than_a_block():
    with pytest.raises(ValueError, match=r"fluid.params.l0 = 0.2: is larger than blocks\[0\]"):
        water(l0=0.2, block=((0.0, 0.0, 0.0), (0.1, 0.6, 0.4)))


def plate(origin=(0.0, -0.04, 0.0), name="plate", h=0.04):
    return ElasticBody(name, BoxMesh((0.4, h, 0.4), (4, 1, 4), origin), Material(**ALU),
                       simply_supported=("xmin", "xmax", "zmin", "zmax"), wetted=("wetted",))


def test_overlapping_bodies():
    with pytest.raises(ValueError, match="overlaps body 'plate'"):
        Scene(bodies=(plate(), plate((0.1, -0.05, 0.0), "second")), analysis="static")


def test_fluid_overlapping_a_body():
    with pytest.raises(ValueError, match=r"fluid.blocks\[0\].*overlaps body 'plate'"):
        Scene(bodies=(plate((0.0, 0.1, 0.0)),), fluid=water(), dt=1e-4, t_end=1e-3)


def test_body_too_thin_for_the_wall_model():
    """A 4 mm baffle with water on both sides cannot hold the 3 particle layers (60 mm at
    l0 = 0.02) behind its wetted face: they would stand in the water on its far side.
    With that side dry the same baffle is accepted (the layers seal it)."""
    gate = ElasticBody("gate", BoxMesh((0.004, 0.2, 0.4), (1, 4, 4), (0.5, 0.1, 0.0), "gate"), Material(**ALU),
                       clamped=("clamped",), wetted=("wetted",))
    tank = ((0.0, 0.0, 0.0), (1.0, 0.8, 0.4))
    both_sides = Fluid(MPSParams(l0=0.02, dim=3), (FluidBlock((0.0, 0.0, 0.0), (0.5, 0.6, 0.4)),
                                                    FluidBlock((0.52, 0.0, 0.0), (1.0, 0.6, 0.4))), Tank(*tank))
    with pytest.raises(ValueError, match=r"fluid.params.l0 = 0.02: the wall model's 3 particle layers .* reach "
                                         r"into fluid.blocks\[1\] on its far side; use l0 <= 0.00133333"):
        Scene(bodies=(gate,), fluid=both_sides, dt=1e-4, t_end=1e-3)
    Scene(bodies=(gate,), fluid=water(block=((0.0, 0.0, 0.0), (0.5, 0.6, 0.4)), tank=tank), dt=1e-4, t_end=1e-3)


def test_rigid_wall_overlapping_the_water():
    wall = Wall((0.3, 0.0, 0.0), (0.35, 0.8, 0.4))
    with pytest.raises(ValueError, match=r"fluid.walls\[0\] = .*overlaps fluid.blocks\[0\]"):
        Fluid(MPSParams(l0=0.02, dim=3), (FluidBlock((0.0, 0.0, 0.0), (0.4, 0.6, 0.4)),),
              Tank((0.0, 0.0, 0.0), (0.4, 0.8, 0.4)), walls=(wall,))


def test_fixed_dt_above_the_cfl_limit():
    """A coupled run refuses a fixed step above C l0 / u_max (Eq 20) and says what to change."""
    scene = build_scene("hydrostatic-plate", "coarse", l0=0.04, dt=0.01, t_end=0.02)
    with pytest.raises(ValueError, match=r"scene.dt = 0.01: above the fluid's CFL limit"):
        simulate(scene, progress=False)


def two_d_water(walls=()):
    return Fluid(MPSParams(l0=0.02, dim=2), (FluidBlock((0.0, 0.0), (0.1, 0.1)),), Tank((0.0, 0.0), (0.2, 0.2)),
                 walls=walls)


@pytest.mark.parametrize("probe, match", [
    (PressureProbe("out", (5.0, 0.1)), r"probe out.point = \(5.0, 0.1\): must lie inside the tank"),
    (PressureProbe("in_wall", (0.17, 0.05)), r"probe in_wall.point = .*: lies inside fluid.walls\[0\]"),
    (HeightProbe("gauge", (3.0,)), r"probe gauge.gauge = \(3.0,\): must lie across the tank"),
    (HeightProbe("gauge", (0.1, 0.1)), r"probe gauge.gauge = .*: must be 1 finite numbers"),
    (FrontProbe("front", float("nan")), r"probe front.y_floor = .*: must be 1 finite numbers"),
    (FrontProbe("front", 5.0), r"probe front.y_floor = 5.0: must lie in the tank's height"),
])
def test_fluid_probes_outside_the_water_are_refused(probe, match):
    """Such probes read NaN or 0 throughout (a pressure outside the tank, a gauge beside it)."""
    with pytest.raises(ValueError, match=match):
        Scene(fluid=two_d_water((Wall((0.16, 0.0), (0.18, 0.1)),)), probes=(probe,), dt=1e-3, t_end=0.01)


def test_probe_names_are_unique():
    """Two probes of one name wrote one column: the first probe's samples were lost."""
    probes = (PressureProbe("a", (0.05, 0.02)), PressureProbe("a", (0.05, 0.05)))
    with pytest.raises(ValueError, match=r"scene.probes = \['a', 'a'\]: probe names must be unique"):
        Scene(fluid=two_d_water(), probes=probes, dt=1e-3, t_end=0.01)


def test_an_error_before_the_first_sample_keeps_its_message():
    """A run that fails before its first sample (here in the settling, at Courant number 1 with
    Eq 4 as printed) raises that error, with an empty partial result (an IndexError hid it)."""
    scene = build_scene("hydrostatic-tank", "coarse", dim=2, settle=0.5, courant=1.0, dt_max=0.02, gradient="paper",
                        wall_pressure="ppe", t_end=0.05)
    with pytest.raises(ValueError, match=r"(Courant number 1|left the domain)") as err:
        simulate(scene, progress=False)
    assert len(err.value.partial.t) == 0
