"""The version of refgov, in the base layer so that any module may name it."""

__version__ = "0.2.0"
