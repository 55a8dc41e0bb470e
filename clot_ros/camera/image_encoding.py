"""Digital numbers as the ``data`` of a sensor_msgs/Image: mono8, or mono16 MSB-aligned.

Pure numpy (the worker process encodes the frames it renders; the node only stamps them).
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

BITS_PER_MONO16 = 16
MAX_MONO8_BITS = 8


@dataclass(frozen=True)
class EncodedImage:
    """One view's frame, ready to be the payload of a sensor_msgs/Image."""

    height_px: int
    width_px: int
    encoding: str  # 'mono8' or 'mono16'
    step: int  # bytes per row
    data: bytes


def image_payload(dn: npt.NDArray[np.uint16], bit_depth: int) -> bytes:
    """Return the image bytes: mono8, or mono16 (little-endian) shifted so the MSB is bit 15."""
    if bit_depth <= MAX_MONO8_BITS:
        return dn.astype(np.uint8).tobytes()
    shifted = np.left_shift(dn, np.uint16(BITS_PER_MONO16 - bit_depth), dtype=np.uint16)
    return shifted.astype('<u2', copy=False).tobytes()


def encode_image(dn: npt.NDArray[np.uint16], bit_depth: int) -> EncodedImage:
    """Encode a (rows, cols) image of digital numbers of ``bit_depth`` bits."""
    height, width = int(dn.shape[0]), int(dn.shape[1])
    mono8 = bit_depth <= MAX_MONO8_BITS
    return EncodedImage(height_px=height, width_px=width,
                        encoding='mono8' if mono8 else 'mono16',
                        step=width * (1 if mono8 else 2), data=image_payload(dn, bit_depth))
