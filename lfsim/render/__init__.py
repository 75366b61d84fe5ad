"""Target light fields: scene files, Mitsuba view rendering, noise-targeted sampling, cache.

``render_views(scene, eyes, display)`` renders one view per eye point whose image grid is the
display's pixel grid on the reference plane z = 0 (``docs/rendering.md``). Mitsuba is imported
only inside the functions that render; the variant is chosen by the caller (entry points),
never at import.
"""

from __future__ import annotations

from .cache import CACHE_VERSION, RenderCache, cache_key, cache_root
from .camera import project_to_pixel, sensor_dict, view_camera
from .raycast import bilinear_lookup, raycast_textured_plane
from .sampling import noise_psnr_db
from .scenes import SCENES_DIR, SceneFile, ensure_assets, load_scene_file, resolve_scene, scene_names
from .settings import (DEFAULT_MAX_SPP, DEFAULT_NOISE_TARGET_DB, DEFAULT_SPP_START, RenderSettings,
                       analyse_scene, choose_settings)
from .views import DEFAULT_VARIANT, RenderInfo, render_views, select_variant

__all__ = [
    "render_views",
    "RenderInfo",
    "RenderSettings",
    "choose_settings",
    "analyse_scene",
    "select_variant",
    "DEFAULT_VARIANT",
    "DEFAULT_NOISE_TARGET_DB",
    "DEFAULT_SPP_START",
    "DEFAULT_MAX_SPP",
    "SceneFile",
    "SCENES_DIR",
    "scene_names",
    "resolve_scene",
    "load_scene_file",
    "ensure_assets",
    "RenderCache",
    "cache_root",
    "cache_key",
    "CACHE_VERSION",
    "view_camera",
    "sensor_dict",
    "project_to_pixel",
    "noise_psnr_db",
    "raycast_textured_plane",
    "bilinear_lookup",
]
