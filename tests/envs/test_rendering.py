import pickle

import numpy as np
import pytest
from scene_helpers import cube_scene

from vihateleop_envs.errors import ConfigError
from vihateleop_envs.rendering import RenderConfig, SceneRenderer


def test_headless_render_shows_the_scene_and_pickles_without_gl_state():
    model, data, _ = cube_scene()
    renderer = SceneRenderer(model, RenderConfig(width=160, height=120, camera="front"))
    frame = renderer.render(data)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    clone = pickle.loads(pickle.dumps(renderer))
    np.testing.assert_array_equal(clone.render(data), frame)
    visual = SceneRenderer(model, RenderConfig(width=160, height=120, camera="front", geoms="visual")).render(data)
    assert not np.array_equal(visual, frame)  # the meshes differ from the collision geometry
    renderer.close()


def test_render_config_errors():
    with pytest.raises(ConfigError, match="collision"):
        RenderConfig(geoms="wireframe")  # type: ignore[arg-type]
    model, _, _ = cube_scene()
    with pytest.raises(ConfigError, match="overview"):
        SceneRenderer(model, RenderConfig(camera="nope"))
