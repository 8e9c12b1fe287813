r"""The plants behind ftsmc's closed loop: Pinocchio's ABA (the compiled loop, :mod:`ftsmc._compiled`)
and MuJoCo (:mod:`ftsmc.plants.mujoco`, the optional extra ``ftsmc[mujoco]``). Both answer the same
question — advance the runs of one job and log what was applied — with the same signature, so that
:func:`ftsmc.simulate` never asks which engine it has beyond picking one (``RunOptions.engine``).
"""
