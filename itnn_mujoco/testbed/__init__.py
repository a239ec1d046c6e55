"""The plants: the MuJoCo pick-and-place testbed and a synthetic plant.

Task files (:mod:`.task`, shipped in ``tasks/``), the scene built from a robot
model (:mod:`.scene`, models in ``models/``), the planned trajectory
(:mod:`.trajectory`), the dm-control environment (:mod:`.environment`), the
disturbances that act on the plant (:mod:`.disturbance`) and a nonlinear
synthetic plant with no MuJoCo (:mod:`.synthetic`).
"""
