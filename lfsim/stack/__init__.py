"""The simulated dual-LCD stack: element models, the model ladder and panel calibration.

Elements (each a frozen dataclass with physical parameters and an ``enabled`` switch):
:class:`SheetPolarizer`, :class:`TNCell`, :class:`Backlight`, :class:`Diffuser`,
:class:`Misalignment`, :class:`LCResponse`; their arrangement in the prototype is
:class:`LCDStack` (paper §4.1). :func:`simulate` renders perceived views through one rung of
the model ladder (``ideal | gamma | tn | prototype``); :func:`rung_report` measures what each rung
changes. Physics, equations and parameter sources: ``docs/physics.md``.
"""

from .characterize import conoscope, effective_gamma, grey_levels_vs_angle, panel_view
from .calibration import calibration_residual, drive_calibration, eye_directions, layer_response
from .compensation import (angular_gain, beta_map, compensation_study, fit_angular_falloff, model_ray_gain,
                           stack_white)
from .elements import Backlight, Diffuser, LCResponse, Misalignment
from .ladder import DEFAULT_RUNG, RUNGS, StackParams, perceived_luminance, psnr_views, rung_report, simulate
from .panel import LCDStack, StackTables, stack_tables
from .polarizer import SheetPolarizer
from .tn_cell import DirectorProfile, TNCell, gooch_tarry_parallel

__all__ = [
    "simulate", "StackParams", "RUNGS", "DEFAULT_RUNG", "rung_report", "psnr_views", "perceived_luminance",
    "LCDStack", "StackTables", "stack_tables",
    "SheetPolarizer", "TNCell", "DirectorProfile", "gooch_tarry_parallel",
    "Backlight", "Diffuser", "Misalignment", "LCResponse",
    "drive_calibration", "layer_response", "eye_directions", "calibration_residual",
    "conoscope", "grey_levels_vs_angle", "effective_gamma", "panel_view",
    "fit_angular_falloff", "angular_gain", "beta_map", "model_ray_gain", "compensation_study", "stack_white",
]
