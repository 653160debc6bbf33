"""The Intel RealSense D415's geometry: the one place its numbers live (metres, degrees).

From a unit's calibration dump (see :mod:`synth.camera_models`): the colour camera sits
15.06 mm to the left of the left IR imager, the right imager 54.78 mm to the right of it, the
dot projector 29 mm to the right of it. Frames: OpenCV axes, x to the right.
"""

from __future__ import annotations

BASELINE_M = 0.05478
"""Left to right IR imager."""
IR_LEFT_IN_RGB_M = (0.01506, 0.0, 0.0)
"""The left (reference) IR imager in the colour camera's frame."""
PROJECTOR_IN_IR_LEFT_M = (0.029, 0.0, 0.0)
"""The dot projector in the left IR imager's frame."""
PROJECTOR_IN_RGB_M = (0.04406, 0.0, 0.0)
"""The dot projector in the colour camera's frame (IR_LEFT_IN_RGB_M + PROJECTOR_IN_IR_LEFT_M)."""
RGB_IN_IR_LEFT_M = (-0.01506, 0.0, 0.0)
"""The colour camera in the left IR imager's frame."""
IR_SIZE_PX = (1280, 720)
"""Native IR image width and height."""
IR_HFOV_DEG = 71.57
"""Horizontal field of view of the IR imagers (square pixels, centred axis)."""
