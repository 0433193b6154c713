"""Training machinery for ``fwexp train``: the CnnMlp policy, the μ/λ curriculum, SB3 callbacks."""
