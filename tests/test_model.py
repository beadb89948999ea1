"""The model built from a scene: the fluid's domain."""
import dataclasses

import pytest

import mpsfsi
import mpsfsi.model


@pytest.mark.parametrize("headroom", [None, 0.25])
def test_the_domain_leaves_headroom_above_the_open_top(headroom):
    scene = mpsfsi.build_scene("dambreak", t_end=0.001)
    fluid = dataclasses.replace(scene.fluid, headroom=headroom)        # None: the tank's height
    model = mpsfsi.model.build(dataclasses.replace(scene, fluid=fluid))
    tank, l0 = scene.fluid.tank, scene.fluid.params.l0
    room = tank.hi[1] - tank.lo[1] if headroom is None else headroom
    assert model.fluid.domain[1][1] == pytest.approx(tank.hi[1] + 4 * l0 + room, rel=1e-12)
