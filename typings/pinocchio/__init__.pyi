"""Type stubs for the parts of Pinocchio (4.x, Boost.Python bindings) that safesync uses.

Pinocchio's compiled module carries no type information, so a checker sees none of its
functions or classes. This stub declares what ``src/safesync`` calls, with the signatures of
the bindings' own docstrings (``help(pinocchio.aba)``); a name safesync starts using must be
added here, with its real signature. Eigen vectors and matrices are NumPy float64 arrays
(eigenpy); Boost.Python enums are ``int`` subclasses with a ``name``.
"""

from collections.abc import Iterator, Sequence
from typing import Any, ClassVar, Generic, TypeVar, overload

import coal
import numpy as np
import numpy.typing as npt

__version__: str

_Array = npt.NDArray[np.float64]
"""What the bindings return (and hold): float64 arrays."""
_ArrayIn = npt.NDArray[np.floating[Any] | np.integer[Any]]
"""What they take: a NumPy array of numbers (eigenpy converts the dtype; lists are refused)."""
_T = TypeVar("_T")

class _StdVec(Generic[_T]):
    """A Boost.Python ``StdVec_*`` container (StdVec_Frame, StdVec_SE3, ...): a mutable
    sequence whose items are copies (assign an edited item back with ``vec[i] = item``)."""

    def __len__(self) -> int: ...
    @overload
    def __getitem__(self, index: int) -> _T: ...
    @overload
    def __getitem__(self, index: slice) -> _StdVec[_T]: ...
    def __setitem__(self, index: int, value: _T) -> None: ...
    def __iter__(self) -> Iterator[_T]: ...
    def __contains__(self, value: object) -> bool: ...

class _Enum(int):
    """A Boost.Python enum value."""

    @property
    def name(self) -> str: ...

class FrameType(_Enum):
    OP_FRAME: ClassVar[FrameType]
    JOINT: ClassVar[FrameType]
    FIXED_JOINT: ClassVar[FrameType]
    BODY: ClassVar[FrameType]
    SENSOR: ClassVar[FrameType]

class ReferenceFrame(_Enum):
    WORLD: ClassVar[ReferenceFrame]
    LOCAL: ClassVar[ReferenceFrame]
    LOCAL_WORLD_ALIGNED: ClassVar[ReferenceFrame]

class ArgumentPosition(_Enum):
    ARG0: ClassVar[ArgumentPosition]
    ARG1: ClassVar[ArgumentPosition]

ARG0: ArgumentPosition
ARG1: ArgumentPosition

class GeometryType(_Enum):
    VISUAL: ClassVar[GeometryType]
    COLLISION: ClassVar[GeometryType]

class Quaternion:
    @staticmethod
    def FromTwoVectors(a: _ArrayIn, b: _ArrayIn) -> Quaternion: ...
    def matrix(self) -> _Array: ...

class SE3:
    rotation: _Array
    translation: _Array
    homogeneous: _Array
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, rotation: _ArrayIn, translation: _ArrayIn) -> None: ...
    @overload
    def __init__(self, array: _ArrayIn) -> None: ...
    @overload
    def __init__(self, clone: SE3) -> None: ...
    @staticmethod
    def Identity() -> SE3: ...
    def inverse(self) -> SE3: ...
    @overload
    def act(self, point: _ArrayIn) -> _Array: ...
    @overload
    def act(self, other: SE3) -> SE3: ...
    def __mul__(self, other: SE3) -> SE3: ...

class Motion:
    linear: _Array
    angular: _Array
    vector: _Array
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, linear: _ArrayIn, angular: _ArrayIn) -> None: ...
    @overload
    def __init__(self, array: _ArrayIn) -> None: ...

class Inertia:
    mass: float
    lever: _Array
    inertia: _Array
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, mass: float, lever: _ArrayIn, inertia: _ArrayIn) -> None: ...
    @overload
    def __init__(self, clone: Inertia) -> None: ...
    def toDynamicParameters(self) -> _Array: ...
    @staticmethod
    def FromDynamicParameters(params: _ArrayIn) -> Inertia: ...
    def __add__(self, other: Inertia) -> Inertia: ...

class Frame:
    name: str
    parentJoint: int
    parentFrame: int
    placement: SE3
    type: FrameType
    inertia: Inertia
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, other: Frame) -> None: ...
    @overload
    def __init__(
        self, name: str, parent_joint: int, placement: SE3, type: FrameType, inertia: Inertia = ...
    ) -> None: ...
    @overload
    def __init__(
        self,
        name: str,
        parent_joint: int,
        parent_frame: int,
        placement: SE3,
        type: FrameType,
        inertia: Inertia = ...,
    ) -> None: ...

class JointData:
    S: _Array
    """The motion subspace (6, nv)."""

class JointModel:
    id: int
    idx_q: int
    idx_v: int
    nq: int
    nv: int
    def shortname(self) -> str: ...
    def createData(self) -> JointData: ...
    @overload
    def calc(self, data: JointData, q: _ArrayIn) -> None: ...
    @overload
    def calc(self, data: JointData, q: _ArrayIn, v: _ArrayIn) -> None: ...

class Data:
    oMi: _StdVec[SE3]
    oMf: _StdVec[SE3]
    M: _Array
    C: _Array
    g: _Array
    tau: _Array
    ddq: _Array

class Model:
    name: str
    nq: int
    nv: int
    njoints: int
    nframes: int
    names: _StdVec[str]
    frames: _StdVec[Frame]
    joints: _StdVec[JointModel]
    parents: _StdVec[int]
    subtrees: _StdVec[_StdVec[int]]
    jointPlacements: _StdVec[SE3]
    inertias: _StdVec[Inertia]
    gravity: Motion
    effortLimit: _Array
    velocityLimit: _Array
    lowerPositionLimit: _Array
    upperPositionLimit: _Array
    armature: _Array
    damping: _Array
    friction: _Array
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, clone: Model) -> None: ...
    def createData(self) -> Data: ...
    def addFrame(self, frame: Frame, append_inertia: bool = True) -> int: ...
    def getFrameId(self, name: str, type: FrameType = ...) -> int: ...
    def existFrame(self, name: str, type: FrameType = ...) -> bool: ...
    def getJointId(self, name: str) -> int: ...

class ModelPool:
    @overload
    def __init__(self, model: Model, size: int = ...) -> None: ...
    @overload
    def __init__(self, other: ModelPool) -> None: ...

class GeometryObject:
    name: str
    parentJoint: int
    parentFrame: int
    placement: SE3
    geometry: coal.CollisionGeometry
    meshPath: str
    meshScale: _Array
    meshColor: _Array
    @overload
    def __init__(
        self,
        name: str,
        parent_joint: int,
        parent_frame: int,
        placement: SE3,
        collision_geometry: coal.CollisionGeometry,
        mesh_path: str = ...,
        mesh_scale: _ArrayIn = ...,
        override_material: bool = ...,
        mesh_color: _ArrayIn = ...,
    ) -> None: ...
    @overload
    def __init__(
        self,
        name: str,
        parent_joint: int,
        placement: SE3,
        collision_geometry: coal.CollisionGeometry,
        mesh_path: str = ...,
        mesh_scale: _ArrayIn = ...,
        override_material: bool = ...,
        mesh_color: _ArrayIn = ...,
    ) -> None: ...
    @overload
    def __init__(self, otherGeometryObject: GeometryObject) -> None: ...

class GeometryModel:
    ngeoms: int
    geometryObjects: _StdVec[GeometryObject]
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(self, other: GeometryModel) -> None: ...
    @overload
    def addGeometryObject(self, geometry_object: GeometryObject) -> int: ...
    @overload
    def addGeometryObject(self, geometry_object: GeometryObject, model: Model) -> int: ...

# --- algorithms (pinocchio_pywrap_default) ---

def neutral(model: Model) -> _Array: ...
def integrate(model: Model, q: _ArrayIn, v: _ArrayIn) -> _Array: ...
def difference(model: Model, q1: _ArrayIn, q2: _ArrayIn) -> _Array: ...
@overload
def dIntegrate(model: Model, q: _ArrayIn, v: _ArrayIn) -> tuple[_Array, _Array]: ...
@overload
def dIntegrate(
    model: Model, q: _ArrayIn, v: _ArrayIn, argument_position: ArgumentPosition
) -> _Array: ...
@overload
def forwardKinematics(model: Model, data: Data, q: _ArrayIn) -> None: ...
@overload
def forwardKinematics(model: Model, data: Data, q: _ArrayIn, v: _ArrayIn) -> None: ...
@overload
def forwardKinematics(model: Model, data: Data, q: _ArrayIn, v: _ArrayIn, a: _ArrayIn) -> None: ...
def updateFramePlacement(model: Model, data: Data, frame_id: int) -> SE3: ...
@overload
def computeFrameJacobian(
    model: Model, data: Data, q: _ArrayIn, frame_id: int, reference_frame: ReferenceFrame
) -> _Array: ...
@overload
def computeFrameJacobian(model: Model, data: Data, q: _ArrayIn, frame_id: int) -> _Array: ...
def aba(model: Model, data: Data, q: _ArrayIn, v: _ArrayIn, tau: _ArrayIn) -> _Array: ...
def rnea(model: Model, data: Data, q: _ArrayIn, v: _ArrayIn, a: _ArrayIn) -> _Array: ...
def crba(model: Model, data: Data, q: _ArrayIn) -> _Array: ...
def computeCoriolisMatrix(model: Model, data: Data, q: _ArrayIn, v: _ArrayIn) -> _Array: ...
def computeGeneralizedGravity(model: Model, data: Data, q: _ArrayIn) -> _Array: ...
@overload
def abaInParallel(
    num_thread: int, pool: ModelPool, q: _ArrayIn, v: _ArrayIn, tau: _ArrayIn
) -> _Array: ...
@overload
def abaInParallel(
    num_thread: int, pool: ModelPool, q: _ArrayIn, v: _ArrayIn, tau: _ArrayIn, a: _ArrayIn
) -> None: ...
@overload
def buildReducedModel(
    model: Model, list_of_joints_to_lock: Sequence[int], reference_configuration: _ArrayIn
) -> Model: ...
@overload
def buildReducedModel(
    model: Model,
    geom_model: GeometryModel,
    list_of_joints_to_lock: Sequence[int],
    reference_configuration: _ArrayIn,
) -> tuple[Model, GeometryModel]: ...
@overload
def buildReducedModel(
    model: Model,
    list_of_geom_models: Sequence[GeometryModel],
    list_of_joints_to_lock: Sequence[int],
    reference_configuration: _ArrayIn,
) -> tuple[Model, _StdVec[GeometryModel]]: ...
@overload
def buildModelFromUrdf(urdf_filename: str, mimic: bool = False) -> Model: ...
@overload
def buildModelFromUrdf(urdf_filename: str, root_joint: JointModel, mimic: bool = False) -> Model: ...
def buildGeomFromUrdf(
    model: Model,
    urdf_filename: str,
    geom_type: GeometryType,
    geometry_model: GeometryModel | None = None,
    package_dirs: str | Sequence[str] | None = None,
    mesh_loader: object = None,
) -> GeometryModel: ...
