"""The paper's algorithm: pure numpy, no simulator.

Basis functions φ(k, x) (:mod:`.basis`), the stacked local networks Ŵ, F
(:mod:`.network`), the dead-zone least squares (6)–(10)
(:mod:`.identification`), the SVD modification (12)–(24)
(:mod:`.modification`), the control laws (3), (11), (25) (:mod:`.law`),
segmented training (:mod:`.segmentation`), the controller that ties them
(:mod:`.controller`) and its validated configuration (:mod:`.config`).
Nothing here imports MuJoCo or dm-control (a test checks it).
"""
