"""Extended 3D-ViTac visual-tactile diffusion policy (point-cloud fusion, encoder, diffusion head).

Not built yet: the policy lands with the policy issue; `train.py` says so when run.
"""
