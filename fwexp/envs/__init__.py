from fwexp.envs.attitude import AttitudeEnv

__all__ = ["AttitudeEnv"]
