"""Turn a :class:`~mpsfsi.scene.Scene` into the sub-models it contains, and nothing more."""
from __future__ import annotations

from dataclasses import dataclass, field

from mpsfsi.scene import Scene


@dataclass
class Model:
    """The built sub-models of a scene.

    Attributes
    ----------
    scene : Scene
    structures : dict of str to ElasticStructure
        One finite element model per elastic body, by name.
    """

    scene: Scene
    structures: dict = field(default_factory=dict)

    @property
    def sizes(self) -> dict:
        """DOFs, elements and nodes summed over the bodies."""
        out = {"dofs": 0, "elements": 0, "nodes": 0}
        for s in self.structures.values():
            for k in out:
                out[k] += s.sizes[k]
        return out


def build(scene: Scene) -> Model:
    """Build the models of ``scene``: an :class:`ElasticStructure` per elastic body."""
    from mpsfsi.structure.body import ElasticStructure  # imported only when a body exists

    return Model(scene, {b.name: ElasticStructure(b, scene.gravity) for b in scene.bodies})
