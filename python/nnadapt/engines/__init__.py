"""Bridges to other engines: MJCF models read with MuJoCo (mjcf) and MuJoCo as the plant (mujoco)."""
