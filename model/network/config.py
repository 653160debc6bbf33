"""The network's switches (:class:`ModelConfig`), its input and output constants, and the
presets (the paper's full model, Ma & Karaman)."""

from __future__ import annotations

from dataclasses import dataclass

from model.completers import check_fill, fill_channels
from model.network.backbones import scaled_channels
from model.network.encoders import DEFAULT_INPUTS, ENCODERS, INPUTS

# Sharpness of the softplus that keeps depth positive, 1/m: exact identity above 20/b = 2 cm.
SOFTPLUS_BETA = 1000.0
# Per-channel statistics used to normalise RGB in [0, 1] (ImageNet, as torchvision's weights).
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)

UPSAMPLING = ("unpool", "deconv", "upproj", "bilinear")
NORMS = ("batch", "group")


@dataclass(frozen=True)
class ModelConfig:
    """The network's switches (defaults: the paper's full model)."""

    encoder: str = "resnet18"
    """Encoder name in ``ENCODERS``: resnet18, resnet34, resnet50, vgg16 (with batch norm)."""
    encoder_weights: str = ""
    """Optional local file with the torchvision state dict of the encoder's backbone (e.g.
    ``resnet18-f37072fd.pth``); nothing is downloaded. The first convolution is adapted to
    the inputs: RGB filters copied, depth and mask filters set to the mean RGB filter."""
    inputs: tuple[str, ...] = DEFAULT_INPUTS
    """Input channels, in this order: ``rgb`` (3), ``depth`` (the fill, 1), ``mask`` (1), and
    with a choice of K fills ``spread`` (K - 1: each fill but the first minus their mean, in
    the depth unit; for a pair, half the second minus the first; 0 where they agree, measured
    pixels included)."""
    upsampling: str = "unpool"
    """Decoder upsampling: ``unpool`` (max-unpooling with the encoder's pooling indices),
    ``deconv`` (4x4 transposed convolution), ``upproj`` (Ma & Karaman's up-projection),
    ``bilinear`` (interpolation, then convolutions)."""
    unet: bool = True
    """U-Net skip connections between encoder and decoder stages of the same stride."""
    residual: bool = True
    """Predict a correction over the input depth (True) or the depth itself (False)."""
    fill: str = "nearest"
    """How the measured depth's holes are filled before the network (``FILLS``): ``none``
    keeps them 0; the others are the classical completers of :mod:`model.completers`, names
    joined by ``+`` their mean (``nearest+joint_bilateral``), and two joined by ``|`` a pair
    (``nearest|joint_bilateral``, needs ``spread`` in ``inputs`` and ``residual``): the network
    gets their mean as ``depth`` and half their difference as ``spread``, and its residual base
    is the mean moved toward either fill by a gate it predicts per pixel (``tanh``, from 0 = the
    mean at the start to +-1 = one fill), its correction added on top. Three or four joined by
    ``|`` (``nearest|joint_bilateral|colorization``) are a choice among them: ``spread`` has a
    channel per fill but the first (its difference to the mean), and the base is the fills
    weighted by a per-pixel softmax over K logits the head predicts (the first fixed at 0; all
    0 at the start = the mean)."""
    early_feedback: bool = False
    """Depth heads at each coarser decoder scale (stride 16, 8, 4, 2), for a multi-scale loss;
    only the early-feedback loss trains them, so a training config with them needs
    ``loss.w_early > 0`` (the paper's full model, ``configs/train/ours.yaml``: 0.5)."""
    rgb_head: bool = False
    """Auxiliary head reconstructing the input RGB (multi-task learning); needs
    ``loss.w_rgb > 0`` in a training config."""
    norm: str = "batch"
    """Normalisation layers: ``batch`` (as torchvision; SyncBatchNorm under multi-GPU DDP) or
    ``group`` (GroupNorm, per sample: small batches, and DDP on CPU equal to one process)."""
    depth_unit_m: float = 0.01
    """Depth (input and predicted correction) is divided by this before the network, metres:
    0.01 = the network sees and predicts centimetres."""
    depth_centre: bool = True
    """Centre the input depth per sample: subtract the mean of its valid (> 0) pixels before
    scaling by ``depth_unit_m``, so the network sees shape, not distance; holes of an unfilled
    input (``fill: none``) stay 0. A direct (non-residual) prediction is then made relative to
    that mean too."""
    depth_reference_m: float = 0.0
    """With ``depth_centre``: > 0 also scales each sample's depth by ``depth_reference_m`` over
    its centre, in and out (the centred input is divided, the predicted correction multiplied,
    by ``centre / depth_reference_m``), so a room at 2 m reaches the network as the same shapes
    at the reference distance would, and its corrections grow with distance as the geometry
    does; 0 = off (differences in ``depth_unit_m`` at every distance)."""
    width: float = 1.0
    """Channel multiplier of the encoder (ResNets: the stem and the four stages, each rounded to
    a multiple of 8) and of ``decoder_channels``; compute falls about as its square. Pretrained
    ``encoder_weights`` need 1."""
    init_depth_m: float = 1.0
    """Without ``residual``: the depth an untrained network predicts everywhere, metres (the
    working range; a head starting at 0 m would spend its first thousands of steps there)."""
    decoder_channels: tuple[int, ...] = (256, 128, 64, 64, 32)
    """Output channels of the decoder levels, coarsest (stride 16) to finest (stride 1)."""

    def __post_init__(self):
        ENCODERS.check(self.encoder)
        bad = [i for i in self.inputs if i not in INPUTS]
        if bad or not self.inputs or len(set(self.inputs)) != len(self.inputs):
            raise ValueError(f"inputs must be distinct names from {INPUTS}, got {self.inputs}")
        if self.upsampling not in UPSAMPLING:
            raise ValueError(f"unknown upsampling {self.upsampling!r} (known: {UPSAMPLING})")
        if self.norm not in NORMS:
            raise ValueError(f"unknown norm {self.norm!r} (known: {NORMS})")
        check_fill(self.fill)
        choice = fill_channels(self.fill) > 1
        if choice != ("spread" in self.inputs):
            raise ValueError(
                f"fill {self.fill!r} with inputs {self.inputs}: a choice of fills ('a|b', "
                "'a|b|c') and the 'spread' input go together (add 'spread' to inputs, or use "
                "one fill)"
            )
        if choice and not self.residual:
            raise ValueError(
                f"fill {self.fill!r}: a choice of fills needs residual (its gate or "
                "softmax moves the residual base)"
            )
        if len(self.decoder_channels) != 5:
            raise ValueError(
                f"decoder_channels needs 5 entries (strides 16 to 1), got {self.decoder_channels}"
            )
        if self.depth_unit_m <= 0:
            raise ValueError(f"depth_unit_m must be > 0, got {self.depth_unit_m}")
        if self.depth_reference_m < 0:
            raise ValueError(f"depth_reference_m must be >= 0, got {self.depth_reference_m}")
        if self.depth_reference_m > 0 and not self.depth_centre:
            raise ValueError("depth_reference_m > 0 needs depth_centre (it scales by the centre)")
        if not 0 < self.width <= 4:
            raise ValueError(f"width must be in (0, 4], got {self.width}")
        if self.width != 1 and self.encoder_weights:
            raise ValueError(
                f"encoder_weights {self.encoder_weights!r} are for the full-width encoder; "
                f"width {self.width} needs 1 (or no pretrained weights)"
            )
        if self.width != 1 and self.encoder == "vgg16":
            raise ValueError("width != 1 is implemented for the ResNet encoders only")

    def encoder_inputs(self) -> tuple[str, ...]:
        """``inputs`` as the encoder's first convolution takes them: ``spread`` once per fill of
        a choice but the first (``INPUT_CHANNELS`` gives each name's channels)."""
        k = fill_channels(self.fill)
        out: list[str] = []
        for name in self.inputs:
            out += [name] * (k - 1 if name == "spread" else 1)
        return tuple(out)

    def decoder_widths(self) -> tuple[int, ...]:
        """``decoder_channels`` times ``width``, each rounded to a multiple of 8 (at least 8)."""
        return tuple(scaled_channels(c, self.width) for c in self.decoder_channels)


# Ma & Karaman (ICRA 2018), "Sparse-to-Dense": ResNet encoder, up-projection decoder without
# skips, RGB + raw sparse depth in, depth out. Their decoder has 4 up-projections and a final
# bilinear x2; ours has 5 up-projections to full resolution, channels halving as theirs.
MA_KARAMAN = ModelConfig(
    inputs=("rgb", "depth"),
    upsampling="upproj",
    unet=False,
    residual=False,
    fill="none",
    early_feedback=False,
    depth_unit_m=1.0,
    depth_centre=False,
    decoder_channels=(256, 128, 64, 32, 16),
)
PRESETS = {"ours": ModelConfig(), "ma_karaman": MA_KARAMAN}
