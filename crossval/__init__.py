"""crossval: a cross-validation suite for multibody dynamics libraries.

Built around the four-pendulum spherical robot of DeJong, Karadogan, Yelamarthi and Hasbany
(J. Intell. Robot. Syst., 2016). See README.md.
"""

__version__ = "0.1.0"
