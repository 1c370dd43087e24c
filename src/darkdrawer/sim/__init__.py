"""Simulation: the hand, the exploration scene and routine, episodes, images.

hand (the MjSpec MPL-like hand) -> scene (an object held in place, free to rotate) -> routine
(the predetermined palpation and grasp keyframes) -> render (object images, figures, videos)
-> simulate (batched rollout and a reference loop) -> show, probe (one episode in pictures;
how much averaged touch tells).
"""
