"""The old home of :mod:`fwexp.nets.policies`: a zip trained before the networks moved pickles its
policy class under this name, and SB3's loader (``resume``, ``trust_pickle``) looks it up here."""
from fwexp.nets.policies import CnnMlpExtractor, TanhMeanPolicy, TimeConv1d  # noqa: F401

__all__ = ["CnnMlpExtractor", "TanhMeanPolicy", "TimeConv1d"]
