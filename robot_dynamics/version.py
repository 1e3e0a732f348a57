"""The package version, importable without the model (Pinocchio) behind ``robot_dynamics``."""
__version__ = '0.1.0'
