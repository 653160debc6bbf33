"""The AprilTag grid board: its config, its OpenCV board, its printable page (board frame:
see :mod:`realdata.calibration`)."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from realdata.config import load_config
from realdata.frames import atomic_write_bytes

INCH_M = 0.0254
# White border around the tag area of a printed board, metres (also the tags' quiet zone).
PAGE_MARGIN_M = 0.010
# Height of the caption's capital letters, metres. The caption sits in a strip of
# CAPTION_STRIP_M added to the bottom margin, its top more than one tag cell below the tags.
CAPTION_HEIGHT_M = 0.004
CAPTION_STRIP_M = 0.006


class CalibrationError(RuntimeError):
    """The board was not found (or not well enough) in a camera's image; names the camera."""


@dataclass(frozen=True)
class BoardConfig:
    """A printed grid of AprilTags (``configs/boards/*.yaml``).

    Attributes:
        dictionary: name of the ``cv2.aruco`` predefined dictionary, e.g. "DICT_APRILTAG_36h11".
        cols: number of tags along x (columns, across the page).
        rows: number of tags along y (rows, down the page).
        tag_size_m: side of one tag's outer black square as printed, metres.
        tag_spacing_m: white gap between neighbouring tags, metres.
        first_id: dictionary id of the top-left tag; ids run row by row from it.
    """

    dictionary: str = "DICT_APRILTAG_36h11"
    cols: int = 4
    rows: int = 3
    tag_size_m: float = 0.05
    tag_spacing_m: float = 0.0125
    first_id: int = 0

    def __post_init__(self) -> None:
        if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"dictionary {self.dictionary!r} is not a cv2.aruco dictionary")
        if self.cols < 1 or self.rows < 1:
            raise ValueError(f"cols and rows must be >= 1, got {self.cols}x{self.rows}")
        if not (self.tag_size_m > 0 and self.tag_spacing_m >= 0):
            raise ValueError(
                f"tag_size_m must be > 0 and tag_spacing_m >= 0, got "
                f"{self.tag_size_m} and {self.tag_spacing_m}"
            )
        n_dict = get_dictionary(self).bytesList.shape[0]
        if self.first_id < 0 or self.first_id + self.n_tags > n_dict:
            raise ValueError(
                f"ids {self.first_id}..{self.first_id + self.n_tags - 1} do not fit "
                f"{self.dictionary} ({n_dict} tags)"
            )

    @property
    def n_tags(self) -> int:
        return self.cols * self.rows

    @property
    def ids(self) -> np.ndarray:
        """(cols * rows,) int32 tag ids, row by row."""
        return np.arange(self.first_id, self.first_id + self.n_tags, dtype=np.int32)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the tag area in metres (outer tag edges)."""
        return (
            self.cols * self.tag_size_m + (self.cols - 1) * self.tag_spacing_m,
            self.rows * self.tag_size_m + (self.rows - 1) * self.tag_spacing_m,
        )

    def tag_origin_m(self, index: int) -> tuple[float, float]:
        """Board (x, y) in metres of the top-left corner of the tag at row-major ``index``."""
        row, col = divmod(index, self.cols)
        pitch = self.tag_size_m + self.tag_spacing_m
        return col * pitch, row * pitch


def load_board(path: str | Path, overrides: list[str] | None = None) -> BoardConfig:
    """Read a board YAML into :class:`BoardConfig`; ``ConfigError`` names the file and key."""
    return load_config(BoardConfig, path, overrides)


def get_dictionary(cfg: BoardConfig) -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, cfg.dictionary))


def make_board(cfg: BoardConfig) -> cv2.aruco.GridBoard:
    """The ``cv2.aruco.GridBoard`` of ``cfg`` in the board frame of this module (metres)."""
    return cv2.aruco.GridBoard(
        (cfg.cols, cfg.rows), cfg.tag_size_m, cfg.tag_spacing_m, get_dictionary(cfg), cfg.ids
    )


def tag_centres_board(cfg: BoardConfig) -> dict[int, np.ndarray]:
    """Tag id -> (3,) centre of the tag in the board frame, metres (z = 0)."""
    half = cfg.tag_size_m / 2
    out = {}
    for i, tag_id in enumerate(cfg.ids):
        x, y = cfg.tag_origin_m(i)
        out[int(tag_id)] = np.array([x + half, y + half, 0.0])
    return out


def _m_to_px(value_m: float, px_per_m: float) -> int:
    return int(round(value_m * px_per_m))


def board_image(cfg: BoardConfig, px_per_m: float, caption: bool = True) -> np.ndarray:
    """The printable board: (H, W) uint8, white page, black tags, at ``px_per_m`` pixels/metre.

    The tag area starts ``round(PAGE_MARGIN_M * px_per_m)`` pixels from the left and top edges
    (that pixel edge is the board origin) and is surrounded by a ``PAGE_MARGIN_M`` white
    margin; with ``caption`` the bottom margin grows by ``CAPTION_STRIP_M`` and holds a line
    (dictionary, tag size, spacing, ids) well outside the tags' quiet zone. Every tag edge is
    rounded to the pixel grid independently, so the printed geometry is exact to half a pixel
    (0.04 mm at 300 dpi).
    """
    width_m, height_m = cfg.size_m
    margin = _m_to_px(PAGE_MARGIN_M, px_per_m)
    w = _m_to_px(width_m, px_per_m) + 2 * margin
    bottom = margin + _m_to_px(CAPTION_STRIP_M, px_per_m) if caption else margin
    h = _m_to_px(height_m, px_per_m) + margin + bottom
    img = np.full((h, w), 255, np.uint8)
    dictionary = get_dictionary(cfg)
    for i, tag_id in enumerate(cfg.ids):
        x0_m, y0_m = cfg.tag_origin_m(i)
        x0, y0 = margin + _m_to_px(x0_m, px_per_m), margin + _m_to_px(y0_m, px_per_m)
        x1 = margin + _m_to_px(x0_m + cfg.tag_size_m, px_per_m)
        y1 = margin + _m_to_px(y0_m + cfg.tag_size_m, px_per_m)
        side = max(x1 - x0, y1 - y0)
        tag = cv2.aruco.generateImageMarker(dictionary, int(tag_id), side, borderBits=1)
        img[y0:y1, x0:x1] = tag[: y1 - y0, : x1 - x0]
    if caption:
        text = (
            f"{cfg.dictionary}  {cfg.cols}x{cfg.rows} tags  tag {cfg.tag_size_m * 1000:g} mm  "
            f"gap {cfg.tag_spacing_m * 1000:g} mm  ids {cfg.first_id}-"
            f"{cfg.first_id + cfg.n_tags - 1}  print at 100%"
        )
        font = cv2.FONT_HERSHEY_SIMPLEX
        (_, th), _ = cv2.getTextSize(text, font, 1.0, 1)
        scale = CAPTION_HEIGHT_M * px_per_m / th
        thickness = max(1, int(round(scale * 1.5)))
        (tw, th), _ = cv2.getTextSize(text, font, scale, thickness)
        if tw > w - 2 * margin:  # a narrow board: shrink the caption to the tag width
            scale *= (w - 2 * margin) / tw
            (tw, th), _ = cv2.getTextSize(text, font, scale, thickness)
        baseline_y = h - bottom + _m_to_px(PAGE_MARGIN_M, px_per_m) // 2 + th
        cv2.putText(img, text, (margin, baseline_y), font, scale, 0, thickness, cv2.LINE_AA)
    return img


def write_board(cfg: BoardConfig, path: str | Path, dpi: float = 300) -> Path:
    """Write the board at true physical scale, as chosen by the suffix of ``path``: PDF (one
    page the size of the board image, black and white) or PNG (8-bit grey, its dpi recorded).
    The image is :func:`board_image` at ``dpi / 0.0254`` pixels per metre. Returns ``path``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".pdf", ".png"):
        raise ValueError(f"{path}: the board is written as .pdf or .png, not {suffix!r}")
    if not dpi > 0:
        raise ValueError(f"dpi must be positive, got {dpi}")
    img = Image.fromarray(board_image(cfg, dpi / INCH_M))
    buf = io.BytesIO()
    if suffix == ".pdf":
        # Bilevel, so that Pillow stores it losslessly (CCITT G4) instead of as a JPEG.
        img = img.convert("1", dither=Image.Dither.NONE)
        img.save(buf, format="PDF", resolution=float(dpi))
    else:
        img.save(buf, format="PNG", dpi=(dpi, dpi))
    atomic_write_bytes(path, buf.getvalue())
    return path
