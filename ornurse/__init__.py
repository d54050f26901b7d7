"""ornurse: the application on top of the libraries.

Layers, top to bottom (no import runs back up):

    ornurse      CLI, experiments, demo
    or_env       operating room (synthetic surgeon, MuJoCo scene, Gymnasium env)
    controllers  motion (mink IK, ruckig) and decision policies
    ttsnet       the cognitive model (SNN, features, classifiers, next instrument)
"""

__version__ = "0.1.0"
