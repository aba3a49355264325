"""Bounds on what one run may ask for, shared by the config layer and the objects that check sizes."""

#: The largest magnitude of a config number: products of three stay finite in float64 (1e300).
MAX_MAGNITUDE = 1e100
#: The most postures, goals, samples, weights or steps one run may ask for: more needs gigabytes
#: and hours, and is a typo more often than not.
MAX_COUNT = 10**7

__all__ = ["MAX_COUNT", "MAX_MAGNITUDE"]
