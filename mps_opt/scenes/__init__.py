"""Scenes: geometry -> particles, reference scales, default end time and what a run measures.

Registry: SCENES[name] is a module-level Scene object with `Params` (frozen dataclass), `defaults`
(overrides of other config sections the scene documents), `check(config)` and `build(config)`."""
from __future__ import annotations

SCENES: dict = {}


def register_scene(scene):
    """Add a Scene object to SCENES under scene.name."""
    SCENES[scene.name] = scene
    return scene


from . import dam_break, roller_bearing, rotating_cylinder, scene_file, seal_gap, still_water  # noqa: E402,F401  (fill the registry)
