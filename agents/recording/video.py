"""An episode as a video file, rendered offscreen from the tracking camera.

The writer is imageio-ffmpeg (`pip install '.[video]'`), which brings its own
ffmpeg binary: nothing to install beside it. H.264 in an .mp4 plays in
browsers and every desktop player. The file appears at its path only once
it is complete (`atomic_files.atomic_path`).
"""

import contextlib
from typing import Iterator

import numpy as np

from hexapod_suite import atomic_files

_ERR_MISSING = (
    '--video needs imageio-ffmpeg: pip install '
    "'hexapod_suite[video]' (or '.[video]' in a checkout)."
)


class VideoWriter:
  """Frames (height, width, 3) uint8 in, one H.264 stream out."""

  def __init__(self, frames_generator):
    self._frames = frames_generator
    self.frames = 0

  def __call__(self, frame: np.ndarray) -> None:
    self._frames.send(np.ascontiguousarray(frame, dtype=np.uint8))
    self.frames += 1


@contextlib.contextmanager
def writer(
    path: str, size: tuple[int, int], fps: float
) -> Iterator[VideoWriter]:
  """A `VideoWriter` for frames of `size` (height, width) at `fps`; the
  file is complete at `path` when the block ends without an error."""
  try:
    import imageio_ffmpeg  # noqa: PLC0415
  except ImportError:
    raise ImportError(_ERR_MISSING) from None
  height, width = size
  with atomic_files.atomic_path(path) as temporary:
    frames = imageio_ffmpeg.write_frames(
        temporary,
        (width, height),
        fps=fps,
        codec='libx264',
        pix_fmt_out='yuv420p',
        quality=7,
        macro_block_size=8,
        output_params=['-f', 'mp4'],
    )
    frames.send(None)  # Starts ffmpeg.
    try:
      yield VideoWriter(frames)
    finally:
      frames.close()


def count_frames(path: str) -> tuple[int, float]:
  """(frames, fps) of a video file, decoded."""
  import imageio_ffmpeg  # noqa: PLC0415

  reader = imageio_ffmpeg.read_frames(path)
  meta = next(reader)
  return sum(1 for _ in reader), float(meta['fps'])
