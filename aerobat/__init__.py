"""aerobat: apprenticeship learning for autonomous helicopter aerobatics.

After Coates, Abbeel & Ng, "Apprenticeship Learning for Helicopter Control".
The world (``aerobat.sim``) and the learning side (estimation, model,
trajectory, control) meet only through flight logs and the plant interface
(``aerobat.plant``).
"""

__version__ = "0.1.0"
