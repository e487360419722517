"""Compiled numba kernels over the flat model buffers (robodyn.model.layout.PackedModel).

One module per algorithm, each headed by its inputs and outputs in Featherstone's symbols:
rnea (inverse dynamics), crba (mass matrix), aba (forward dynamics), coriolis, regressor,
derivatives (of RNEA, ABA and a simulation step), kinematics; simulation runs the staged
stepper. Shared pieces: spatial (3-vectors, spatial algebra, joints and the packed model's
accessors), common (joint terms, finiteness checks, single-sample workspaces), trig.

Kernels know nothing of names, files or errors: public wrappers validate and reshape, kernels
compute. Every kernel takes a batch (leading axis N) and is allocation-free per body.
"""
