"""The off-axis view camera: an eye point whose image grid is the display's pixel grid on z = 0.

For eye ``e`` and a display window of ``W × H`` pixels of pitch ``pp`` centred at ``(cx, cy)``
on the reference plane z = 0, the view is a pinhole camera at ``e`` looking along −z (up = +y)
with

* horizontal field of view ``2·atan(W·pp / (2·e_z))`` (so the film is exactly as wide as the
  window at distance ``e_z``), the vertical one following from the film's aspect ``W/H``;
* principal-point offset ``((cx − e_x)/(W·pp), −(cy − e_y)/(H·pp))`` in film units (Mitsuba 3's
  ``principal_point_offset_x/y``; its y axis runs down the film), which slides the film so its
  rectangle is the window on z = 0;
* a box reconstruction filter of one pixel, so film pixel ``(row, col)`` integrates exactly the
  rays through display pixel ``(row, col)`` of the reference plane and its centre ray passes
  through that pixel's centre. Row 0 is the top of the display.

``tests/test_render_camera.py`` checks this with emissive markers (same pixel from every eye on
z = 0, predicted parallax off it) and with an analytic ray-cast of a textured plane.

References
----------
Chen et al. 2014, §3 (target views sampled at the reference plane); DESIGN.md §2.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Display, check_eyes

__all__ = ["view_camera", "sensor_dict", "project_to_pixel"]

#: Near/far clip distances of the view cameras, metres.
NEAR_CLIP_M = 1e-3
FAR_CLIP_M = 1e4


def view_camera(eye, display: Display) -> dict:
    """Pinhole parameters of the view from ``eye`` (see the module docstring).

    Parameters
    ----------
    eye : (3,) float, metres
        Eye point, display frame, z > 0.
    display : Display
        The window whose pixel grid the view samples.

    Returns
    -------
    dict with ``origin_m (3,)``, ``fov_x_deg``, ``principal_point (2,)`` (film units),
    ``width``, ``height``.
    """
    e = check_eyes(eye, name="eye")[0]
    wm, hm = display.size_m
    cx, cy = display.center_m
    return {
        "origin_m": [float(v) for v in e],
        "fov_x_deg": math.degrees(2.0 * math.atan(0.5 * wm / e[2])),
        "principal_point": [float((cx - e[0]) / wm), float(-(cy - e[1]) / hm)],
        "width": display.width,
        "height": display.height,
    }


def sensor_dict(eye, display: Display, *, pixel_format: str = "rgb") -> dict:
    """A Mitsuba ``perspective`` sensor dict for the view from ``eye`` (load with ``mi.load_dict``)."""
    import mitsuba as mi

    cam = view_camera(eye, display)
    ex, ey, ez = cam["origin_m"]
    return {
        "type": "perspective",
        "fov": cam["fov_x_deg"],
        "fov_axis": "x",
        "principal_point_offset_x": cam["principal_point"][0],
        "principal_point_offset_y": cam["principal_point"][1],
        "near_clip": NEAR_CLIP_M,
        "far_clip": FAR_CLIP_M,
        "to_world": mi.ScalarTransform4f().look_at(origin=[ex, ey, ez], target=[ex, ey, ez - 1.0],
                                                   up=[0.0, 1.0, 0.0]),
        "film": {
            "type": "hdrfilm",
            "width": display.width,
            "height": display.height,
            "pixel_format": pixel_format,
            "component_format": "float32",
            "rfilter": {"type": "box"},
        },
    }


def project_to_pixel(points, eye, display: Display) -> np.ndarray:
    """Where the view from ``eye`` sees scene points: continuous pixel coordinates ``(M, 2)`` (u, v).

    The ray from the eye through point ``q`` meets z = 0 at ``e + (q − e)·e_z/(e_z − q_z)``;
    :meth:`Display.to_pixel` turns that into ``(u, v)`` (pixel ``(row, col)`` has its centre at
    ``(col + 0.5, row + 0.5)``). Points must lie in front of the eye (``q_z < e_z``).
    """
    e = check_eyes(eye, name="eye")[0]
    q = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if np.any(q[:, 2] >= e[2]):
        raise ValueError("project_to_pixel: points must lie in front of the eye (z < eye z)")
    t = e[2] / (e[2] - q[:, 2])                      # (M,)
    p = e[None, :] + (q - e[None, :]) * t[:, None]   # (M, 3), on z = 0
    u, v = display.to_pixel(p[:, 0], p[:, 1])
    return np.stack([u, v], axis=-1)
