"""tfa-lightning: Task-Focused visual Attention (Abolghasemi et al., CVPR 2019) with PyBullet, Lightning and Hydra."""
__version__ = "0.1.0"
