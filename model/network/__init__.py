"""The network family of "Depth Completion with RGB Prior": every modelling choice a switch.

An encoder from a registry (ResNet-18/34/50, VGG-16 with batch norm; torchvision layouts) takes the
chosen inputs (RGB, the input depth, its validity mask); a decoder built from the encoder's
per-stage channels and strides goes back to full resolution, upsampling by max-unpooling
with the encoder's pooling indices, deconvolution, Ma & Karaman's up-projection or bilinear
interpolation, with or without U-Net skips. With ``residual`` the output is a correction of
the filled input depth (the fill is made by the data pipeline, see ``ModelConfig.fill``)::

    d_hat = softplus_b(fill(d_raw) + depth_unit * f(rgb, fill(d_raw), mask))

where ``softplus_b(x) = log(1 + exp(b x)) / b`` with b = 1000 / m keeps the output positive
and trainable everywhere, and equals x exactly (in float32) for x > 2 cm. Output heads are
zero-initialised, so an untrained residual network returns its input fill exactly wherever
the fill has depth; without ``residual`` the head's bias starts at ``init_depth_m``.
Optional heads: early feedback (a depth map at each coarser decoder scale) and an
auxiliary RGB reconstruction.

Modules: :mod:`~model.network.config` (:class:`ModelConfig`, presets),
:mod:`~model.network.backbones` (ResNet, VGG in torchvision's layouts),
:mod:`~model.network.encoders`, :mod:`~model.network.decoder`, :mod:`~model.network.net`.
"""

from model.network.config import (
    MA_KARAMAN,
    NORMS,
    PRESETS,
    RGB_MEAN,
    RGB_STD,
    SOFTPLUS_BETA,
    UPSAMPLING,
    ModelConfig,
)
from model.network.decoder import DecoderLevel, UpProjection, ZeroInsert
from model.network.encoders import (
    ENCODERS,
    INPUT_CHANNELS,
    INPUTS,
    EncoderInfo,
    EncoderOutput,
    ResNetEncoder,
    VGGEncoder,
)
from model.network.net import DepthCompletionNet, NetOutput, batch_to_group_norm, count_parameters

__all__ = [
    "DecoderLevel",
    "DepthCompletionNet",
    "ENCODERS",
    "EncoderInfo",
    "EncoderOutput",
    "INPUTS",
    "INPUT_CHANNELS",
    "MA_KARAMAN",
    "ModelConfig",
    "NORMS",
    "NetOutput",
    "PRESETS",
    "RGB_MEAN",
    "RGB_STD",
    "ResNetEncoder",
    "SOFTPLUS_BETA",
    "UPSAMPLING",
    "UpProjection",
    "VGGEncoder",
    "ZeroInsert",
    "batch_to_group_norm",
    "count_parameters",
]
