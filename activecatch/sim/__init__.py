"""The digital twin: scene, runtime, thrower, cameras."""

from activecatch.sim.scene import NAMES, SCENE_XML, SceneIndex, load_model

__all__ = ["NAMES", "SCENE_XML", "SceneIndex", "load_model"]
