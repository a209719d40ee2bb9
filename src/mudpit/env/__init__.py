"""MDP layer (Section 3.1): observation, action mapping and command filter, TICR reward."""
