"""Where one closed-loop RK4 step of experiment 5.4 spends its time (cProfile, sorted by own time).

Usage: python benchmarks/profile_step.py [T]
"""

import cProfile
import pstats
import sys

import ftsmc

T = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
plant, nominal = ftsmc.paper_two_link(False), ftsmc.paper_two_link(True)
ctrl = ftsmc.ANFNFSMC(nominal)
ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(1.25), [2.0, 0.5], T=1e-3, dt=1e-4)  # compile
prof = cProfile.Profile()
prof.enable()
ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(1.25), [2.0, 0.5], T=T, dt=1e-4, disturbance="paper")
prof.disable()
pstats.Stats(prof).sort_stats("tottime").print_stats(12)
