"""Exceptions of robot_dynamics: one root class, subclasses that say what and where."""


class RobotDynamicsError(Exception):
    """Base class of every error robot_dynamics raises on purpose."""


class ModelLoadError(RobotDynamicsError, ValueError):
    """A model source (file, URDF string, bundled name) could not be turned into a model.

    The message names the source, and where it applies the link and field, and says how to fix it.
    """

    def __init__(self, message, *, source=None, link=None, field=None, joint=None):
        self.source = source
        self.link = link
        self.field = field
        self.joint = joint
        where = []
        if source is not None:
            where.append(str(source))
        if link is not None:
            where.append(f'link {link!r}')
        if joint is not None:
            where.append(f'joint {joint!r}')
        if field is not None:
            where.append(f'field {field!r}')
        super().__init__(f"{': '.join(where)}: {message}" if where else message)


class InvalidDHTable(ModelLoadError):
    """A DH model file breaks the schema (missing field, bad value, non-physical inertia)."""


class UnknownLink(RobotDynamicsError, ValueError):
    """A link or frame name (or 1-based index) that the model does not have."""


class JointMismatch(RobotDynamicsError, ValueError):
    """Joint names that do not match the model's joints."""


class GripperJointsWarning(UserWarning):
    """A URDF loaded with gripper or finger joints as movable joints of the arm (say which to lock)."""
