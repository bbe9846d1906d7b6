"""The seated human body, shared by the simulation, the levels and the game's avatar:
anthropometry of a subject (``subject``) and the vectorised trunk, girdle and arm
kinematics with the two-link arm IK (``arm_ik``). Pure data and numpy, no simulator."""
