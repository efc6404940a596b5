"""Type stubs for the parts of coal (collision geometry, Boost.Python bindings) that safesync
uses: the shapes of the stick drawing of ``safesync animate --format html``."""

class CollisionGeometry: ...

class Sphere(CollisionGeometry):
    radius: float
    def __init__(self, radius: float, /) -> None: ...

class Cylinder(CollisionGeometry):
    radius: float
    halfLength: float
    def __init__(self, radius: float, length: float, /) -> None: ...
