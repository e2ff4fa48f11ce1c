"""voxray: volume visualization that is correct first and fast on a plain CPU.

>>> import voxray
>>> vol = voxray.datasets.phantom("ct", 128)
>>> img = voxray.render(vol, tf="ct-bone", size=(256, 256))
>>> voxray.save_image(img, "bone.png")
"""

from . import datasets, io
from ._core import __version__ as _core_version
from .camera import Camera
from .colormaps import to_display8
from .errors import Cancelled, FormatError, LoadError, VoxrayError
from .image import save_image, to_srgb8
from .io import (
    detect_format,
    list_series,
    load,
    load_dicom,
    load_metaimage,
    load_nifti,
    load_nrrd,
    load_numpy,
    load_raw,
    load_slices,
    load_tiff,
    save,
)
from .lights import DirectionalLight, EnvironmentLight, PointLight
from .mesh import Mesh, dividing_cubes, marching_cubes, render_mesh
from .render import (
    CancelToken,
    get_num_threads,
    gradient,
    render,
    render_progressive,
    set_num_threads,
)
from .settings import RenderSettings
from .slicing import Plane, SlicePlane, orientation_letters, sample, slice
from .transfer import (
    TransferFunction,
    TransferFunction2D,
    TransferFunctionError,
    TransferFunctionSet,
    presets,
)
from .volume import Volume


def view(volume, settings=None, **options):
    """Opens `volume` in the browser viewer (see :func:`voxray.viewer.view`): returns the
    running viewer, with ``.url`` and ``.close()``."""
    from .viewer import view as _view  # (the server's packages load only when used)

    return _view(volume, settings, **options)


__version__ = "0.1.0"
assert _core_version == __version__, "the compiled extension is out of date: run `make build`"

__all__ = [
    "render_progressive",
    "view",
    "CancelToken",
    "DirectionalLight",
    "EnvironmentLight",
    "PointLight",
    "Cancelled",
    "Camera",
    "RenderSettings",
    "FormatError",
    "LoadError",
    "TransferFunction",
    "TransferFunction2D",
    "TransferFunctionError",
    "TransferFunctionSet",
    "Volume",
    "VoxrayError",
    "datasets",
    "detect_format",
    "list_series",
    "get_num_threads",
    "gradient",
    "Mesh",
    "dividing_cubes",
    "marching_cubes",
    "render_mesh",
    "Plane",
    "SlicePlane",
    "orientation_letters",
    "sample",
    "slice",
    "io",
    "load",
    "load_dicom",
    "load_metaimage",
    "load_nifti",
    "load_nrrd",
    "load_numpy",
    "load_raw",
    "load_slices",
    "load_tiff",
    "presets",
    "render",
    "save",
    "save_image",
    "to_display8",
    "to_srgb8",
    "set_num_threads",
]
